"""Across scans: the column and the walls do not move, the heading changes only as the car turns.

A single scan already gives its answer (`perceive`); the tracker only
rejects the rare one whose heading jumps away from where the last ones put
it, plus what the car turned since (a wrong corner taken for the column
turns the heading by 90° or 180°). A new heading is believed once
`confirm` scans in a row agree on it, so one bad scan at the start cannot
lock the tracker out.
"""

from __future__ import annotations

from carbot.angles import wrap
from carbot.perception.result import Perception, failed


class HeadingTracker:
    def __init__(self, max_jump: float = 0.17, confirm: int = 3):
        """`max_jump`: the most (rad) a heading may differ from the expected one;
        `confirm`: how many scans in a row must agree on a new heading to believe it."""
        self.max_jump = max_jump
        self.confirm = confirm
        self.heading: float | None = None   # the heading believed, after the last update
        self._candidate: float | None = None
        self._agreeing = 0

    def update(self, result: Perception, turned: float = 0.0) -> Perception:
        """`result` of the latest scan, `turned` the car's rotation (rad, CCW) since the previous scan."""
        for attribute in ("heading", "_candidate"):
            if getattr(self, attribute) is not None:
                setattr(self, attribute, float(wrap(getattr(self, attribute) + turned)))
        if not result.ok or result.heading is None:  # ok means a heading
            return result
        if self.heading is None or abs(wrap(result.heading - self.heading)) <= self.max_jump:
            self.heading, self._candidate, self._agreeing = result.heading, None, 0
            return result
        # A jump: believe it only when it comes back, scan after scan.
        if self._candidate is not None and abs(wrap(result.heading - self._candidate)) <= self.max_jump:
            self._agreeing += 1
        else:
            self._agreeing = 1
        self._candidate = result.heading
        if self._agreeing >= self.confirm:
            self.heading, self._candidate, self._agreeing = result.heading, None, 0
            return result
        return failed("heading_jump", result.points)
