"""The results file of a table (`--json-out`): JSON Lines, one record per trial as it finishes.

    {"table": "carbot swarm", "settings": {"max_steps": 200}}                 <- the header, first line
    {"formation": "square4", "seed": 3, "reverse": "disabled", "result": {...}}  <- one line per trial

Each line is written whole and flushed, so a table killed halfway leaves every finished trial in
the file and at most one cut-off last line. Resuming reads the records back (a cut-off last line is
dropped, and cut off the file before anything is appended) and runs only the jobs not in it; the
header's settings must be the ones of the run that resumes, or the table would mix two experiments.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TextIO

from carbot.errors import UserError
from carbot.trials.job import Job


def plain(value: Any) -> Any:
    """`value` as JSON gives it back (numpy scalars to numbers, tuples to lists): a result fresh from a
    trial and the same result read from the file are then equal, and so are the tables made of them."""
    return json.loads(json.dumps(value, default=_number))


def _number(value: Any) -> Any:
    if hasattr(value, "item"):  # a numpy scalar
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON")


class ResultsFile:
    """The file a table streams its results into. Made, it has read what an earlier run finished into
    `done` (with `resume`) and written nothing; `open` starts the writing."""

    def __init__(self, path: str | Path, table: str, settings: Mapping[str, Any], resume: bool):
        self.path = Path(path)
        self.header = {"table": table, "settings": plain(dict(settings))}
        self.done: dict[Job, dict] = {}
        kept = 0  # bytes of the file to keep: the whole lines of an earlier run
        if resume and self.path.exists():
            kept = self._read()
        self._kept = kept
        self._file: TextIO | None = None

    def open(self) -> None:
        """Start writing: after the earlier run's whole lines when resuming, else anew with the header."""
        try:
            if self._kept:
                os.truncate(self.path, self._kept)  # a cut-off last line would swallow the next record
            self._file = open(self.path, "a" if self._kept else "w", encoding="utf-8")
        except OSError as exc:
            raise UserError(f"--json-out {self.path}: cannot write ({exc.strerror or exc})") from None
        if not self._kept:
            self._write(self.header)

    def _read(self) -> int:
        """Read an earlier run's records into `done`; the bytes of the file that are whole lines of it."""
        try:
            data = self.path.read_bytes()
        except OSError as exc:
            raise UserError(f"--json-out {self.path}: cannot read ({exc.strerror or exc})") from None
        # Every record ends in a newline: what follows the last one is empty, or a line cut off as the
        # run was killed (dropped: that trial runs again).
        *whole, _cut = data.split(b"\n")
        kept = 0
        for number, line in enumerate(whole, start=1):
            try:
                record = json.loads(line)
            except ValueError:
                raise UserError(f"{self.path}:{number}: not a JSON line; the file is not a table's results "
                                f"(use another --json-out, or drop --resume to write it anew)") from None
            if number == 1:
                self._check_header(record)
            else:
                self._remember(record, number)
            kept += len(line) + 1
        return kept

    def _check_header(self, record: Any) -> None:
        if not isinstance(record, dict) or record.get("table") != self.header["table"]:
            raise UserError(f"{self.path}: not the results of {self.header['table']} --trials (its first line "
                            f"is not their header); use another --json-out, or drop --resume to write it anew")
        theirs, ours = record.get("settings"), self.header["settings"]
        if theirs != ours:
            theirs = theirs if isinstance(theirs, dict) else {}
            differ = sorted(k for k in set(theirs) | set(ours) if theirs.get(k) != ours.get(k))
            raise UserError(f"{self.path}: written with other settings ({', '.join(differ)}); resuming would mix "
                            f"two experiments in one table: use another --json-out, or drop --resume")

    def _remember(self, record: Any, number: int) -> None:
        try:
            result = record["result"]
            job = Job.from_key({name: value for name, value in record.items() if name != "result"})
        except (KeyError, TypeError, ValueError):
            raise UserError(f"{self.path}:{number}: not a trial's record (formation, seed, result)") from None
        self.done[job] = result

    def append(self, job: Job, result: dict) -> None:
        self._write({**job.key(), "result": result})

    def _write(self, record: dict) -> None:
        assert self._file is not None, "open() first"
        self._file.write(json.dumps(record, default=_number) + "\n")
        self._file.flush()  # a killed run keeps every line written so far

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
