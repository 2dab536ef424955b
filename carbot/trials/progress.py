"""How far a table is, on stderr: a tqdm bar on a terminal, plain lines elsewhere.

tqdm, not rich: one small pure-Python package that does only this, writes to any stream and
computes the ETA from the trials of this run (a resumed table's earlier ones count as done, not
as fast). A bar redraws one line with carriage returns, which a CI log or a file keeps as one long
garbled line: off a terminal the progress is a plain line per twentieth of the table instead.
"""

from __future__ import annotations

import importlib.util
import sys
import time
from typing import TextIO

MODES = ("auto", "bar", "lines", "off")  # auto: the bar on a terminal (with tqdm installed), else lines


def has_bar() -> bool:
    return importlib.util.find_spec("tqdm") is not None


class Progress:
    def __init__(self, total: int, done: int = 0, mode: str = "auto", stream: TextIO | None = None):
        self.stream = stream or sys.stderr
        if mode == "auto":
            mode = "bar" if self.stream.isatty() and has_bar() else "lines"
        self.mode, self.total, self.done, self.initial = mode, total, done, done
        self.started = time.monotonic()
        self._bar = None
        if mode == "bar":
            from tqdm import tqdm

            tqdm.monitor_interval = 0  # no monitor thread: the local pool forks after the bar has started
            self._bar = tqdm(total=total, initial=done, file=self.stream, unit="trial", dynamic_ncols=True)
        elif mode == "lines" and done:
            self._line(f"{done}/{total} trials already done")

    def advance(self) -> None:
        self.done += 1
        if self._bar is not None:
            self._bar.update(1)
        elif self.mode == "lines" and self._worth_a_line():
            self._line(f"{self.done}/{self.total} trials, {_duration(self.elapsed())}{self._eta()}")

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()

    def elapsed(self) -> float:
        return time.monotonic() - self.started

    def _worth_a_line(self) -> bool:
        step = max(1, self.total // 20)
        return self.done == self.total or (self.done - self.initial) % step == 0

    def _eta(self) -> str:
        ran = self.done - self.initial
        if ran == 0 or self.done == self.total:
            return ""
        return f", about {_duration(self.elapsed() / ran * (self.total - self.done))} left"

    def _line(self, text: str) -> None:
        print(f"  {text}", file=self.stream, flush=True)


def _duration(seconds: float) -> str:
    seconds = round(seconds)
    if seconds < 60:
        return f"{seconds} s"
    minutes, seconds = divmod(seconds, 60)
    if minutes < 60:
        return f"{minutes} min {seconds:02d} s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours} h {minutes:02d} min"
