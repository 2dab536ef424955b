"""Scan files: one lidar revolution per line of JSON, as `carbot lidar record` writes them.

    {"t": 1765630000.123, "points": [[quality, angle_deg, distance_mm], ...]}

`t` is the scan's start in unix seconds; `points` are exactly the tuples
rplidar's `iter_scans` yields (returns only: distance > 0, device frame,
clockwise degrees, millimetres), so any script using that library can write
these files too.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import TextIO

from carbot.errors import UserError

Point = tuple[int, float, float]


def write_scan(out: TextIO, t: float, points: Iterable[Point]) -> None:
    out.write(json.dumps({"t": t, "points": [list(p) for p in points]}) + "\n")


def read_scans(path: str | Path) -> Iterator[tuple[float, list[Point]]]:
    """Yield (t, points) per line; a malformed line is a UserError naming the file and line."""
    try:
        lines = Path(path).read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise UserError(f"{path}: cannot read ({exc.strerror or exc})") from None
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
            points = [(int(q), float(a), float(d)) for q, a, d in record["points"]]
            yield float(record["t"]), points
        except (ValueError, TypeError, KeyError) as exc:
            raise UserError(f"{path}:{number}: not a scan line ({exc})") from None
