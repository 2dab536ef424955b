"""The arcs a car can drive in one step, and whether one keeps clear of cars and walls.

A car cannot move sideways: a step is an arc, the steering angle held for a
distance (negative: reversing). Clearance is checked along the arc in the
car's relative global frame (the car at the origin). Another car r metres away may itself step up to half of
its free distance (r - body_clearance)/2 meanwhile, so this car's path must
keep body_clearance plus that much from it: two cars stepping at once then
stay apart (the formation library's safe-step rule, applied to car bodies),
and moving away from a car is always allowed. Walls and the column keep
their own clearances.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from carbot.daemon.config import SafetyConfig
from carbot.perception import Perception
from carbot.world.bicycle import Bicycle
from carbot.world.geometry import Pose

_PATH_SAMPLES = 8  # points along an arc at which clearance is checked, its end included

_WALL_NORMALS = {"north": (0.0, 1.0), "south": (0.0, -1.0), "east": (1.0, 0.0), "west": (-1.0, 0.0)}


@dataclass(frozen=True)
class CarStep:
    steering: float   # rad, positive left
    distance: float   # m along the arc, positive forward
    end: Pose         # where the body's centre ends, relative to where it starts (global frame)

    @property
    def length(self) -> float:
        return abs(self.distance)

    @property
    def direction(self) -> float:
        """The displacement's direction, global frame (rad)."""
        return math.atan2(self.end.y, self.end.x)


def arcs(bicycle: Bicycle, heading: float, length: float, reverse: bool, steerings: int = 15,
         fractions: tuple[float, ...] = (1.0, 0.5, 0.25, 0.125)) -> list[CarStep]:
    """The steps to choose from: `steerings` angles across the lock, each driven for these
    fractions of `length`, forward and (if allowed) backwards."""
    limit = bicycle.config.max_steering
    start = Pose(0.0, 0.0, heading)
    distances = [f * length for f in fractions] + ([-f * length for f in fractions] if reverse else [])
    return [CarStep(float(a), d, bicycle.advance(start, float(a), d))
            for a in np.linspace(-limit, limit, steerings) for d in distances]


def path(bicycle: Bicycle, heading: float, step: CarStep) -> np.ndarray:
    """Points of the body's centre along the step (relative to where it starts), its end last."""
    start = Pose(0.0, 0.0, heading)
    ends = [bicycle.advance(start, step.steering, step.distance * f)
            for f in np.linspace(1.0 / _PATH_SAMPLES, 1.0, _PATH_SAMPLES)]
    return np.array([(p.x, p.y) for p in ends])


def obstruction(points: np.ndarray, seen: Perception, returns: np.ndarray, safety: SafetyConfig) -> str | None:
    """What a step along `points` would come too close to, or None. `returns`: the scan's
    points (N x 2, relative, global frame)."""
    if seen.neighbours:
        cars = np.array([(n.x, n.y) for n in seen.neighbours])
        now = np.hypot(cars[:, 0], cars[:, 1])
        # A car already too close (a bad start, a pushed car): at least do not get closer.
        needed = np.minimum(now, safety.body_clearance + (now - safety.body_clearance) / 2)
        gaps = np.hypot(points[:, None, 0] - cars[None, :, 0], points[:, None, 1] - cars[None, :, 1])
        worst = int(np.argmin(gaps.min(axis=0) - needed))
        if gaps[:, worst].min() < needed[worst]:
            return f"a car {now[worst]:.1f} m away"
    if len(returns):
        gaps = np.hypot(points[:, None, 0] - returns[None, :, 0], points[:, None, 1] - returns[None, :, 1])
        if gaps.min() < safety.point_clearance:
            return "something the lidar sees"
    for wall in seen.walls:
        normal = np.array(_WALL_NORMALS[wall.side])
        if (points @ normal).max() > wall.distance - safety.wall_clearance:
            return f"the {wall.side} wall"
    if seen.column is not None:
        if np.hypot(points[:, 0] - seen.column[0], points[:, 1] - seen.column[1]).min() < safety.column_clearance:
            return "the column"
    return None
