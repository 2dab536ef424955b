"""The room frame: where a car stands, from what its own scan shows, in a frame every car shares.

Origin at the centre of the reference column, x east, y north (the global
frame's axes, DESIGN.md §1), metres. No car needs to talk to another for
it: the column's centre stands `column_from_north` and `column_from_east`
from the north and east walls, so the distances to those two walls give the
lidar's position (to millimetres); with one of them not seen, the column
seen gives it (its position relative to the lidar, negated; centimetres). Headings are the global frame's, so a
relative position (x_j − x_i, y_j − y_i) only needs the car's own position
added. The lidar sits at the car's centre (DESIGN.md §1): its position is
the car's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from carbot.perception.config import PerceptionConfig
from carbot.perception.result import Perception


@dataclass(frozen=True)
class RoomPose:
    x: float        # m east of the column's centre
    y: float        # m north of it
    heading: float  # rad, CCW from east
    source: str     # "column" or "walls": what gave the position


def locate(seen: Perception, config: PerceptionConfig) -> RoomPose | None:
    """The car's pose in the room frame, or None when its perception cannot tell it."""
    if not seen.ok or seen.heading is None:
        return None
    # The walls first: long lines of many returns, they place the car within millimetres, where the
    # column's few returns on its near faces put its centre some centimetres off.
    walls = {w.side: w.distance for w in seen.walls}
    if "north" in walls and "east" in walls:
        return RoomPose(config.column_from_east - walls["east"], config.column_from_north - walls["north"],
                        float(seen.heading), "walls")
    if seen.column is not None and seen.column_seen:
        return RoomPose(-float(seen.column[0]), -float(seen.column[1]), float(seen.heading), "column")
    return None

def to_room(pose: RoomPose, relative: np.ndarray) -> np.ndarray:
    """Positions relative to the car (global frame, ... x 2) in the room frame."""
    return np.asarray(relative, dtype=float) + (pose.x, pose.y)


def from_room(pose: RoomPose, points: np.ndarray) -> np.ndarray:
    """Room-frame positions (... x 2) relative to the car, global frame: `to_room`'s inverse."""
    return np.asarray(points, dtype=float) - (pose.x, pose.y)

