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
class ColumnCandidate:
    """A corner holding something that passes for the column (a `walls_ambiguous` scan's)."""

    heading: float                  # rad: the car's heading if this is the column
    offset: tuple[float, float]     # m, global frame that heading gives: its fit less where the walls put it
    weight: tuple[float, float]     # m^-2: 1/variance of that offset per axis (0: that face not seen)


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
    # Seen with both faces where the walls put it, precisely enough to tell it from a look-alike.
    column_exact: bool = field(default=False, compare=False)
    # Not ok, walls seen: the corners that look like the column, and (heading, could the column be
    # there unseen) for each of the four ways the walls allow (HeadingTracker decides over scans).
    candidates: tuple[ColumnCandidate, ...] = field(default=(), compare=False)
    quarters: tuple[tuple[float, bool], ...] = field(default=(), compare=False)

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
