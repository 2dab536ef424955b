"""What perception says about one scan."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# Why there is no answer; "ok" when there is one.
STATUSES = {
    "ok": "heading and neighbours found",
    "bad_scan": "the scan's arrays are not three equally long lists of numbers",
    "too_few_points": "too few valid returns to see the room",
    "no_walls": "no two straight walls of a rectangular room are seen",
    "no_column": "the walls are seen, but the reference column is in none of the room's corners",
    "walls_ambiguous": "the column would fit in more than one corner: north cannot be told",
    "heading_jump": "the heading jumped away from the last scans' (HeadingTracker): an outlier, rejected",
    "hint_off": "the column is hidden, and the heading tracked so far does not fit the walls",
}


@dataclass(frozen=True)
class Neighbour:
    """Another car, relative to the lidar, in the global frame (x east, y north, m)."""

    x: float
    y: float
    range: float    # m
    bearing: float  # rad, counter-clockwise from east
    yaw: float      # its long axis' direction, rad modulo pi (front and back look alike)
    points: int     # returns it was fitted to


@dataclass(frozen=True)
class Wall:
    """A wall of the room: which one, its distance from the lidar and how many returns lie on it."""

    side: str        # "north", "east", "south" or "west"
    distance: float  # m, along its normal
    points: int


@dataclass(frozen=True)
class Perception:
    status: str
    heading: float | None = None                # rad, the car's forward axis, CCW from east
    column: tuple[float, float] | None = None   # its centre relative to the lidar, global frame (m)
    neighbours: tuple[Neighbour, ...] = ()
    walls: tuple[Wall, ...] = ()
    points: int = 0                             # valid returns used
    reason: str = field(default="", compare=False)
    column_seen: bool = True                    # False: heading from the walls and a hint (`perceive`)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def to_json(self) -> dict:
        """The `carbot perceive` line: positions relative to the lidar, global frame, metres, degrees."""
        return {
            "status": self.status,
            "heading_deg": None if self.heading is None else round(float(np.degrees(self.heading)), 3),
            "column": None if self.column is None else {"x": round(self.column[0], 4), "y": round(self.column[1], 4)},
            "neighbours": [{"x": round(n.x, 4), "y": round(n.y, 4)} for n in self.neighbours],
        }


def failed(status: str, points: int = 0) -> Perception:
    return Perception(status=status, points=points, reason=STATUSES[status])


def as_published(seen: Perception) -> Perception:
    """What a car publishes of a perception (and `carbot replay` perceives again): the column placed
    by the heading hint without being seen is `no_column`, whatever the hint gave."""
    return seen if seen.column_seen or not seen.ok else failed("no_column", seen.points)
