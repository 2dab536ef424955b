"""`carbot run` as its own process against a HilWorld car, and what it logs, for the HIL daemon tests.

The child runs this tree's carbot (PYTHONPATH) with the real rplidar and
pigpio clients, pointed at the car's fake A1M8 (through a link that follows
unplugging) and its fake pigpiod. Its stderr is read by a thread, each line
stamped with time.monotonic() on arrival, the clock the fakes record on.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# The defaults, but a short ESC arming (2 s on a car) so that the suite stays fast, and forward only: the
# fault tests cut a step short at its forward cruise pulse. No restart of a frozen pigpiod: the default
# would ask this machine's systemd to restart its pigpiod.
TEST_CONFIG = "car: a\ndrive: {throttle: {arm_s: 0.2, reverse: disabled}, restart_frozen: []}\n"


class Carbot:
    """A running `carbot run`; a context manager that kills it (if still alive) on leaving."""

    def __init__(self, car, config: Path, env: dict[str, str] | None = None):
        self.car = car
        self._lock = threading.Lock()
        self._arrived = threading.Condition(self._lock)
        self._lines: list[tuple[float, str]] = []
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "carbot.cli", "run", "--config", str(config), "--lidar", car.port,
             "--pigpio", car.pigpio_address],
            env={**os.environ, "PYTHONPATH": str(ROOT), **(env or {})},
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        self._reader = threading.Thread(target=self._read, name="carbot-stderr", daemon=True)
        self._reader.start()

    def __enter__(self) -> Carbot:
        return self

    def __exit__(self, *exc) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()
        self._reader.join()

    @property
    def lines(self) -> list[tuple[float, str]]:
        with self._lock:
            return list(self._lines)

    def log(self) -> str:
        """The child's stderr so far, for assertion messages."""
        return "".join(line for _, line in self.lines)

    def wait_for_line(self, pattern: str, timeout: float, after: float = -1.0) -> float:
        """The arrival time of the first line matching `pattern` (a regex) that came after `after`;
        AssertionError with the log if none does within `timeout` s or the child exits first."""
        regex = re.compile(pattern)
        deadline = time.monotonic() + timeout
        seen = 0
        with self._arrived:
            while True:
                for t, line in self._lines[seen:]:
                    if t > after and regex.search(line):
                        return t
                seen = len(self._lines)
                left = deadline - time.monotonic()
                if left <= 0 or (self.proc.poll() is not None and not self._reader.is_alive()):
                    raise AssertionError(f"no line matching {pattern!r} within {timeout} s; carbot's log:\n"
                                         + "".join(line for _, line in self._lines))
                self._arrived.wait(min(left, 0.1))

    def signal(self, sig: int) -> float:
        """Send `sig`; the time it was sent."""
        self.proc.send_signal(sig)
        return time.monotonic()

    def _read(self) -> None:
        for line in self.proc.stderr:
            with self._arrived:
                self._lines.append((time.monotonic(), line))
                self._arrived.notify_all()
        with self._arrived:
            self._arrived.notify_all()
