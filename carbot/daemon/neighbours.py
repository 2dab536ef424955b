"""The other cars: those in this scan, plus those it misses that the scan shows are still there.

Cars shade each other: from most places one car is behind another, and a
planner that forgets it wants the wrong place; and the car detector misses
a car now and then, which would send a car that is in its place off again.
A car last seen where the scan now shows something nearer along the same
bearing (hidden), or returns where it stood (missed), is kept; one whose
place the scan sees through has moved, and is dropped. The formation says
how many other cars there are: beyond that many, the ones remembered longest
go first (a car that drove off while hidden leaves its old place behind it
in memory, a phantom that would skew the view). Positions are relative to
this car, global frame; the car's own steps (odometry) shift the remembered
ones.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from carbot.angles import wrap
from carbot.perception import Neighbour, Perception

MATCH_RADIUS = 0.35   # m: a car seen this close to a remembered one is the same car
SHADE_MARGIN = 0.3    # m: what hides a car must be at least this much nearer than it
MOVING = 0.03         # m between two scans: more than perception's scatter on a car standing still (1 cm)


@dataclass(frozen=True)
class _Remembered:
    neighbour: Neighbour
    seen_at: float


class NeighbourMemory:
    def __init__(self, others: int, keep_s: float = 60.0, car_length: float = 0.45, car_width: float = 0.30):
        self.others = others  # how many other cars there are
        self.keep_s = keep_s
        self.car_length = car_length
        self.car_width = car_width
        self._cars: list[_Remembered] = []

    def moved(self, displacement: tuple[float, float]) -> None:
        """This car moved by `displacement` (global frame, m): everything else shifts the other way."""
        dx, dy = displacement
        self._cars = [replace(c, neighbour=_at(c.neighbour, c.neighbour.x - dx, c.neighbour.y - dy))
                      for c in self._cars]

    def forget(self) -> None:
        self._cars = []

    def update(self, seen: Perception, scan_angle: np.ndarray, scan_distance: np.ndarray, now: float) -> Perception:
        """`seen` with the remembered cars that the scan shows hidden added (`seen` must be ok);
        scan_angle/distance: the scan in the body frame."""
        kept = [_Remembered(n, now) for n in seen.neighbours]
        if len(seen.neighbours):
            here = np.array([(n.x, n.y) for n in seen.neighbours])
        else:
            here = np.empty((0, 2))
        body_bearing = wrap(np.asarray(scan_angle) + seen.heading)  # scan angles in the global frame
        for old in sorted(self._cars, key=lambda c: -c.seen_at):
            if len(kept) >= self.others:
                break
            n = old.neighbour
            if len(here) and np.hypot(*(here - (n.x, n.y)).T).min() < MATCH_RADIUS:
                continue  # seen again: the fresh measurement is in `kept`
            if now - old.seen_at <= self.keep_s and self._still_there(n, body_bearing, np.asarray(scan_distance)):
                kept.append(old)
        self._cars = kept
        return replace(seen, neighbours=tuple(c.neighbour for c in kept))

    def _still_there(self, n: Neighbour, bearing: np.ndarray, distance: np.ndarray) -> bool:
        """Within the car's width as the scan sees it: is every return nearer than the car (it is
        hidden), or do returns fall on its outline (the detector missed it)?"""
        half = np.arctan2(self.car_width / 2, max(n.range, 1e-6))
        within = np.abs(wrap(bearing - n.bearing)) <= half
        if not within.any():
            return False
        hidden = (distance[within] < n.range - SHADE_MARGIN).all()
        on_it = (np.abs(distance[within] - n.range) < self.car_length / 2 + 0.05).any()
        return bool(hidden or on_it)


def _at(n: Neighbour, x: float, y: float) -> Neighbour:
    return replace(n, x=float(x), y=float(y), range=float(np.hypot(x, y)), bearing=float(np.arctan2(y, x)))


def moving(before: Perception, now: Perception, within: float) -> bool:
    """Whether a car within `within` (m) of this one is moving: seen in both perceptions (taken with
    this car at rest) more than MOVING apart. A car planning on one scan of a car mid-step sees it
    smeared and where it no longer is; two cars stepping at once so plan into each other."""
    if not before.neighbours:
        return False
    earlier = np.array([(n.x, n.y) for n in before.neighbours])
    for n in now.neighbours:
        if n.range <= within:
            shift = np.hypot(*(earlier - (n.x, n.y)).T).min()
            if MOVING < shift < MATCH_RADIUS:
                return True
    return False
