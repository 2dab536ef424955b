"""The other cars: those in this scan, plus those it misses that the scan shows are still there.

Cars shade each other: from most places one car is behind another, and a
planner that forgets it wants the wrong place; and the car detector misses
a car now and then, which would send a car that is in its place off again.
A car last seen where the scan now shows something nearer along the same
bearing (hidden), or returns where it stood (missed), is kept; one whose
place the scan sees through has moved, and is dropped, and so is one that
would stand in a wall or the column (their returns at its range are not the
car: a remembered place drifts with odometry). The formation says
how many other cars there are: beyond that many, the ones remembered longest
go first (a car that drove off while hidden leaves its old place behind it
in memory, a phantom that would skew the view). Positions are relative to
this car, global frame; the car's own steps (odometry) shift the remembered
ones, and the column, which does not move, corrects that shift: where the
scan finds it against where odometry put it is how far odometry was off
(a step ends centimetres to decimetres from where it was planned to).
A car hidden for longer than KEEP_S is let go: behind the car that hides it,
it may have stepped on, and where the cars seen put its place (hidden.py) is
a better guess than where it once was.

Not all that is planned with is known to be a car: the room map keeps things
never seen to move in ("unconfirmed": a car that has not moved yet, or a bin
that passes for one) while fewer cars are confirmed than there are others.
A car once confirmed stays so in memory, and a hidden one that the scan shows
still there takes its slot before any unconfirmed thing does: otherwise the
bin in a corner stands in for every car hidden behind another. And a thing
remembered unconfirmed is not brought back where the room map now calls what
this scan fitted there furniture: its returns would show it "still there"
for good.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from carbot.angles import wrap
from carbot.perception import Neighbour, Perception
from carbot.planner.motion import Footprint

KEEP_S = 10.0         # s a hidden car is remembered: four or five steps
MATCH_RADIUS = 0.35   # m: a car seen this close to a remembered one is the same car
SHADE_MARGIN = 0.3    # m: what hides a car must be at least this much nearer than it
MOVING = 0.03         # m between two scans: more than perception's scatter on a car standing still (1 cm)
ROOM_SLACK = 0.05     # m: how far a car's outline may seem to reach into a wall or the column (fits' scatter)
FOOTPRINT = Footprint(0.45, 0.30)  # m: the cars' outline where none is given
_NORMALS = {"north": (0.0, 1.0), "east": (1.0, 0.0), "south": (0.0, -1.0), "west": (-1.0, 0.0)}


@dataclass(frozen=True)
class _Remembered:
    neighbour: Neighbour
    seen_at: float
    confirmed: bool = True  # known to be a car (the room map saw it move in), not only kept as one


class NeighbourMemory:
    def __init__(self, others: int, keep_s: float = KEEP_S, footprint: Footprint = FOOTPRINT,
                 column_size: float = 0.30):
        self.others = others  # how many other cars there are
        self.keep_s = keep_s
        self.footprint = footprint
        self.column_size = column_size
        self._cars: list[_Remembered] = []
        self._column: tuple[float, float] | None = None  # where the last update saw it, moved since
        self._moved = False
        self.added = 0  # remembered cars the last update added (after the scan's own)

    def moved(self, displacement: tuple[float, float]) -> None:
        """This car moved by `displacement` (global frame, m): everything else shifts the other way."""
        dx, dy = displacement
        self._shift(-dx, -dy)
        if self._column is not None:
            self._column = (self._column[0] - dx, self._column[1] - dy)
        self._moved = True

    def forget(self) -> None:
        self._cars, self._column = [], None

    def _shift(self, dx: float, dy: float) -> None:
        self._cars = [replace(c, neighbour=_at(c.neighbour, c.neighbour.x + dx, c.neighbour.y + dy))
                      for c in self._cars]

    def update(self, seen: Perception, scan_angle: np.ndarray, scan_distance: np.ndarray, now: float,
               unconfirmed: Sequence[Neighbour] | None = (), furniture: Sequence[Neighbour] = ()) -> Perception:
        """`seen` with the remembered cars that the scan shows hidden added (`seen` must be ok);
        scan_angle/distance: the scan in the body frame; `unconfirmed`: those of seen.neighbours not
        known to be cars, the likeliest first (RoomMap.unconfirmed): a hidden car takes the place of
        the last of them. None: the scan was not sorted (the room map had no place for the car):
        what it remembers as a car is one, the rest is unconfirmed, and every one seen is kept.
        `furniture`: what this scan fitted as cars and the room map left out as furniture (RoomMap.left_out)."""
        if self._moved and self._column is not None and seen.column is not None:
            error = (seen.column[0] - self._column[0], seen.column[1] - self._column[1])
            if np.hypot(*error) < MATCH_RADIUS:
                self._shift(*error)
            else:  # the step went far off its plan (or the column is not the one seen before)
                self._cars = []
        self._column, self._moved = seen.column, False
        sorted_out = unconfirmed is not None
        candidates = seen.neighbours if unconfirmed is None else unconfirmed  # may not be cars
        confirmed = [n for n in seen.neighbours if n not in candidates]
        # A car confirmed before is one still, where no car confirmed now accounts for it.
        known = [c.neighbour for c in self._cars if c.confirmed and not _matches(c.neighbour, confirmed)]
        doubtful = [n for n in candidates if not _matches(n, known)]
        sure = [_Remembered(n, now) for n in seen.neighbours if n not in doubtful]
        kept = sure + [_Remembered(n, now, confirmed=False) for n in doubtful]
        self.added = 0
        # Most scans see every other car and none is unconfirmed: then none remembered is looked at.
        if len(kept) < self.others or (doubtful and sorted_out):
            hidden = [c for c in self._hidden(kept, seen, scan_angle, scan_distance, now)
                      if c.confirmed or not _matches(c.neighbour, furniture)]
            # The cars known, seen or hidden, first; then the unconfirmed things, seen before remembered.
            # A scan not sorted keeps every one it sees (which of them are cars it cannot tell).
            staying = sure if sorted_out else kept
            cars = [c for c in hidden if c.confirmed][:max(self.others - len(staying), 0)]
            seen_doubtful = kept[len(sure):]
            if sorted_out:
                seen_doubtful = seen_doubtful[:max(self.others - len(sure) - len(cars), 0)]
            free = max(self.others - len(sure) - len(cars) - len(seen_doubtful), 0)
            rest = [c for c in hidden if not c.confirmed][:free]
            kept = sure + seen_doubtful + cars + rest
            self.added = len(cars) + len(rest)
        self._cars = kept
        if self.added == 0 and len(kept) == len(seen.neighbours):
            return seen  # none remembered added: the perception as it is (dataclasses.replace costs more)
        return replace(seen, neighbours=tuple(c.neighbour for c in kept))

    def _hidden(self, kept: list[_Remembered], seen: Perception, scan_angle: np.ndarray,
                scan_distance: np.ndarray, now: float) -> list[_Remembered]:
        """The remembered cars, latest seen first, that are not in `kept` (the scan's) but that the scan
        shows still there, as many as there are other cars at most."""
        body_bearing = wrap(np.asarray(scan_angle) + seen.heading)  # scan angles in the global frame
        remembered = sorted(self._cars, key=lambda c: -c.seen_at)
        poses = np.array([(c.neighbour.x, c.neighbour.y, c.neighbour.yaw) for c in remembered]).reshape(-1, 3)
        possible = ~off_the_floor(poses, self.footprint, seen, self.column_size)
        scan = [c.neighbour for c in kept]  # this scan's
        hidden: list[_Remembered] = []
        for old, can_stand in zip(remembered, possible):
            if len(hidden) >= self.others:
                break
            n = old.neighbour
            if _matches(n, scan):
                continue  # seen again: the fresh measurement is in `kept`
            if can_stand and now - old.seen_at <= self.keep_s and \
                    self._still_there(n, body_bearing, np.asarray(scan_distance)):
                hidden.append(old)
        return hidden

    def _still_there(self, n: Neighbour, bearing: np.ndarray, distance: np.ndarray) -> bool:
        """Within the car's width as the scan sees it: is every return nearer than the car (it is
        hidden), or do returns fall on its outline (the detector missed it)?"""
        half = np.arctan2(self.footprint.width / 2, max(n.range, 1e-6))
        within = np.abs(wrap(bearing - n.bearing)) <= half
        if not within.any():
            return False
        hidden = (distance[within] < n.range - SHADE_MARGIN).all()
        on_it = (np.abs(distance[within] - n.range) < self.footprint.length / 2 + 0.05).any()
        return bool(hidden or on_it)


def _matches(n: Neighbour, others: Sequence[Neighbour]) -> bool:
    """Whether one of `others` stands within MATCH_RADIUS of `n`: the same car."""
    return any(math.hypot(o.x - n.x, o.y - n.y) < MATCH_RADIUS for o in others)


def off_the_floor(poses: np.ndarray, footprint: Footprint, seen: Perception, column_size: float) -> np.ndarray:
    """Which cars (x, y, yaw: N x 3, relative, global frame) of outline `footprint` cannot stand
    where they are: a corner beyond a wall `seen` found, or the outline into the column (taken as
    the circle its faces touch), by more than ROOM_SLACK."""
    corners = footprint.corners(poses)  # N x 4 x 2
    beyond = np.zeros(len(poses), dtype=bool)
    for wall in seen.walls:
        beyond |= (corners @ np.array(_NORMALS[wall.side]) > wall.distance + ROOM_SLACK).any(axis=1)
    if seen.column is not None:
        beyond |= footprint.distance(np.asarray(seen.column), poses) < column_size / 2 - ROOM_SLACK
    return beyond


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
