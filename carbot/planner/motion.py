"""The arcs a car can drive in one step, and whether one keeps clear of cars and walls.

A car cannot move sideways: a step is an arc, the steering angle held for a
distance (negative: reversing). Clearance is checked along the arc in the
car's relative global frame (the car at the origin), body outline to body
outline: two cars side by side may pass closer than nose to nose. Two cars
that see each other split the free gap between them by the line that
separates their bodies widest, halfway across it; each keeps its body
body_gap / 2 on its own side of that line while it steps (a buffered Voronoi
cell). Both draw the same line from where they stand, so two cars stepping
at once, in any timing, stay body_gap apart; either may drive along the
line or away from it. A car already closer (a fit off, a push) only must
not come closer to where the other stands. Every lidar return, the walls
and the column keep their own clearances.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from carbot.angles import TWO_PI
from carbot.kinematics.bicycle import Bicycle
from carbot.kinematics.geometry import Pose, outlines
from carbot.perception import Perception
from carbot.planner.config import SafetyConfig

_PATH_SAMPLES = 8  # poses along an arc at which clearance is checked, its end included
_PATH_FRACTIONS = np.linspace(0.0, 1.0, _PATH_SAMPLES + 1)  # of its length: where those poses are, its start first
_PATH_FRACTIONS.setflags(write=False)
WALL_BAND = 0.05  # m: a return this close to a wall's line is the wall's (it stands still)
REVERSE_PENALTY = 1.2  # reversing (a double tap, and back) counts this much longer than driving forward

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


@dataclass(frozen=True)
class Arcs:
    """Steps to choose from, as arrays (a plan weighs a few hundred and drives one): each one's
    steering (rad), distance (m, negative reversing) and where the body ends (x, y, yaw; relative
    to where it starts, global frame)."""

    steering: np.ndarray  # K
    distance: np.ndarray  # K
    ends: np.ndarray      # K x 3

    def __len__(self) -> int:
        return len(self.distance)

    def step(self, k: int) -> CarStep:
        x, y, yaw = self.ends[k].tolist()
        return CarStep(float(self.steering[k]), float(self.distance[k]), Pose(x, y, yaw))

    def where(self, keep: np.ndarray) -> Arcs:
        """The arcs `keep` (a mask or indices) selects."""
        return Arcs(self.steering[keep], self.distance[keep], self.ends[keep])


def arcs(bicycle: Bicycle, heading: float, length: float, reverse: bool, steerings: int = 15,
         fractions: tuple[float, ...] = (1.0, 0.5, 0.25, 0.125)) -> Arcs:
    """The steps to choose from: `steerings` angles across the lock, each driven for these
    fractions of `length`, forward and (if allowed) backwards."""
    distances = [f * length for f in fractions] + ([-f * length for f in fractions] if reverse else [])
    angles = _steerings(bicycle.config.max_steering, steerings)
    ends = bicycle.along_arcs(Pose(0.0, 0.0, heading), angles.tolist(), np.array(distances))  # S x D x 3
    return Arcs(np.repeat(angles, len(distances)), np.tile(distances, steerings), ends.reshape(-1, 3))


@functools.lru_cache(maxsize=8)
def _steerings(limit: float, count: int) -> np.ndarray:
    """`count` steering angles evenly across the lock (read-only): the same for every plan, made once."""
    angles = np.linspace(-limit, limit, count)
    angles.setflags(write=False)
    return angles


def reach(poses: np.ndarray, goal: np.ndarray, radius: float, reverse: bool) -> np.ndarray:
    """How far (m) a car at each pose (x, y, yaw) must drive to pass over `goal` (x, y): a full-lock
    turn towards it, then straight on (Dubins' CS path; a goal inside the turning circle on its
    side is reached around the other one, which overestimates a little); backwards too if
    `reverse`, counted REVERSE_PENALTY longer."""
    dx, dy = goal[0] - poses[:, 0], goal[1] - poses[:, 1]
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    ahead, left = c * dx + s * dy, c * dy - s * dx  # the goal in each car's own frame
    # Turning left and right (and, reversing, backwards left and right) in one call: rows of one array.
    ways = 4 if reverse else 2
    length = _turn_then_straight(np.concatenate([ahead, ahead, -ahead, -ahead][:ways]),
                                 np.concatenate([left, -left, left, -left][:ways]), radius).reshape(ways, -1)
    forward = np.minimum(length[0], length[1])
    if not reverse:
        return forward
    return np.minimum(forward, REVERSE_PENALTY * np.minimum(length[2], length[3]))


def _turn_then_straight(ahead: np.ndarray, left: np.ndarray, radius: float) -> np.ndarray:
    """Length of a left turn at `radius` until facing the point (ahead, left), then straight to it;
    inf for a point inside the turning circle."""
    u, v = ahead, left - radius                      # from the circle's centre
    d = np.hypot(u, v)
    with np.errstate(invalid="ignore", divide="ignore"):
        tangent = np.arctan2(v, u) - np.arccos(np.clip(radius / d, -1.0, 1.0))  # where the car leaves the circle
    arc = np.mod(tangent + np.pi / 2, TWO_PI)       # from the start, at -90° round the centre
    arc = np.where(arc > TWO_PI - 1e-9, 0.0, arc)
    return np.where(d >= radius, radius * arc + np.sqrt(np.maximum(d * d - radius * radius, 0.0)), np.inf)


def paths(bicycle: Bicycle, heading: float, steps: list[CarStep]) -> np.ndarray:
    """Poses (x, y, yaw) of the body along each step relative to where it starts (steps x poses x 3):
    that first, the end last."""
    start = Pose(0.0, 0.0, heading)
    distances = np.array([step.distance for step in steps]).reshape(-1, 1) * _PATH_FRACTIONS
    return bicycle.along_arcs(start, [step.steering for step in steps], distances)


@dataclass(frozen=True)
class Footprint:
    """A car's outline (m): this car's and, as perception fits them, the others'."""

    length: float
    width: float

    def corners(self, poses: np.ndarray) -> np.ndarray:
        """The outline's corners at each pose (x, y, yaw): poses x 4 x 2."""
        return outlines(poses, self.length, self.width)

    def distance(self, points: np.ndarray, poses: np.ndarray) -> np.ndarray:
        """Signed distance (m) from each point (..., 2) to the outline at each pose: poses x ...;
        negative inside."""
        shape = (len(poses),) + (1,) * (points.ndim - 1)
        dx = points[None, ..., 0] - poses[:, 0].reshape(shape)
        dy = points[None, ..., 1] - poses[:, 1].reshape(shape)
        c, s = np.cos(poses[:, 2]).reshape(shape), np.sin(poses[:, 2]).reshape(shape)
        # In place where a temporary would do: these arrays are poses x points, the plan's biggest.
        qu = c * dx
        qu += s * dy
        np.abs(qu, out=qu)
        qu -= self.length / 2
        qv = c * dy
        qv -= s * dx
        np.abs(qv, out=qv)
        qv -= self.width / 2
        inside = np.maximum(qu, qv)
        np.minimum(inside, 0.0, out=inside)
        np.maximum(qu, 0.0, out=qu)
        np.maximum(qv, 0.0, out=qv)
        outside = np.hypot(qu, qv, out=qu)
        outside += inside
        return outside

    def nearest(self, points: np.ndarray, poses: np.ndarray) -> np.ndarray:
        """The outline's point nearest each point (n x 2) at each pose (n x 3): n x 2 (a point inside
        is its own)."""
        c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
        dx, dy = points[:, 0] - poses[:, 0], points[:, 1] - poses[:, 1]
        u = np.clip(c * dx + s * dy, -self.length / 2, self.length / 2)
        v = np.clip(c * dy - s * dx, -self.width / 2, self.width / 2)
        return np.column_stack([poses[:, 0] + c * u - s * v, poses[:, 1] + s * u + c * v])

    def dividing_lines(self, here: np.ndarray, others: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For this outline at `here` (x, y, yaw) and each other car (O x 3), the direction that
        separates the two widest: its unit normal towards the other (O x 2), how far this outline
        reaches along it (O) and the free gap across it (O; negative: they overlap). Two apart are
        separated widest across their closest points; two overlapping, least deep across a side."""
        mine = self.corners(here[None])[0]                              # 4 x 2
        theirs = self.corners(others)                                   # O x 4 x 2
        count = len(others)
        both = np.concatenate([mine[None].repeat(count, 0), theirs], axis=1).reshape(-1, 2)   # (O x 8) x 2
        boxes = np.concatenate([others[:, None].repeat(4, 1), here[None, None].repeat(count, 0).repeat(4, 1)],
                               axis=1).reshape(-1, 3)
        pulls = (self.nearest(both, boxes) - both).reshape(count, 8, 2)  # each corner to the other outline
        closest = pulls[np.arange(count), np.argmin(np.hypot(pulls[..., 0], pulls[..., 1]), axis=1)]
        yaws = np.column_stack([np.full(count, here[2]), others[:, 2]])[..., None] + [0.0, np.pi / 2]
        sides = np.stack([np.cos(yaws), np.sin(yaws)], axis=-1).reshape(count, 4, 2)
        length = np.hypot(closest[:, 0], closest[:, 1])[:, None]
        across = np.where(length > 1e-9, closest / np.maximum(length, 1e-9), sides[:, 0])  # touching: no direction
        axes = np.concatenate([sides, across[:, None]], axis=1)
        a = np.einsum("kd,oad->oak", mine, axes)                         # O x 5 axes x 4 corners
        b = np.einsum("okd,oad->oak", theirs, axes)
        ahead, behind = b.min(-1) - a.max(-1), a.min(-1) - b.max(-1)
        best = np.argmax(np.maximum(ahead, behind), axis=1)
        rows = np.arange(count)
        sign = np.where(ahead[rows, best] >= behind[rows, best], 1.0, -1.0)
        normals = axes[rows, best] * sign[:, None]
        gaps = np.maximum(ahead, behind)[rows, best]
        return normals, np.einsum("kd,od->ok", mine, normals).max(axis=1), gaps

    def gaps(self, poses: np.ndarray, others: np.ndarray) -> np.ndarray:
        """Gap (m) between this outline at each pose and each other car (x, y, yaw): poses x others;
        negative where they overlap. Between two convex outlines apart the gap is a corner's; they
        overlap unless one of their four side directions separates them."""
        mine = self.corners(poses)      # P x 4 x 2
        theirs = self.corners(others)   # O x 4 x 2
        gap = np.minimum(self.distance(mine, others).min(axis=-1).T,   # P x O
                         self.distance(theirs, poses).min(axis=-1))
        yaws = np.concatenate([np.broadcast_to(poses[:, None, 2], gap.shape)[..., None] + [0, np.pi / 2],
                               np.broadcast_to(others[None, :, 2], gap.shape)[..., None] + [0, np.pi / 2]], axis=-1)
        axes = np.stack([np.cos(yaws), np.sin(yaws)], axis=-1)              # P x O x 4 x 2
        a = np.einsum("pkd,poad->poak", mine, axes)                          # P x O x 4 axes x 4 corners
        b = np.einsum("okd,poad->poak", theirs, axes)
        apart = (a.max(-1) < b.min(-1)) | (b.max(-1) < a.min(-1))
        return np.where(apart.any(axis=-1), gap, -np.abs(gap))


def cornered(bicycle: Bicycle, ends: np.ndarray, seen: Perception, safety: SafetyConfig,
             footprint: Footprint) -> np.ndarray:
    """Which end poses (x, y, yaw; relative, global frame) would leave a car that cannot reverse no way
    on: a quarter turn at full lock either way runs into a wall or the column. A car facing a wall
    close up can only wait; it must not drive there."""
    limit = bicycle.config.max_steering
    distances = np.linspace(0.0, math.pi / 2 * bicycle.tightest_circle(), _PATH_SAMPLES + 1)[1:]
    stuck = np.ones(len(ends), dtype=bool)
    for steering in (-limit, limit):
        turn = bicycle.along(Pose(0.0, 0.0, 0.0), steering, distances)  # in the car's own frame
        c, s = np.cos(ends[:, 2:3]), np.sin(ends[:, 2:3])
        poses = np.stack([ends[:, :1] + c * turn[:, 0] - s * turn[:, 1],
                          ends[:, 1:2] + s * turn[:, 0] + c * turn[:, 1], ends[:, 2:3] + turn[:, 2]], axis=-1)
        corners = footprint.corners(poses.reshape(-1, 3)).reshape(len(ends), -1, 2)
        blocked = np.zeros(len(ends), dtype=bool)
        for wall in seen.walls:
            blocked |= (corners @ np.array(_WALL_NORMALS[wall.side])).max(axis=1) > wall.distance - safety.wall_gap
        if seen.column is not None:
            blocked |= np.hypot(poses[..., 0] - seen.column[0],
                                poses[..., 1] - seen.column[1]).min(axis=1) < safety.column_clearance
        stuck &= blocked
    return stuck


def obstructions(paths: np.ndarray, seen: Perception, returns: np.ndarray, safety: SafetyConfig,
                 footprint: Footprint) -> list[str | None]:
    """What each step along `paths` (`paths`: steps x poses x (x, y, yaw), relative to where the car
    stands, global frame) would come too close to, or None. `returns`: the scan's points (N x 2,
    relative, global frame). Whatever is already too close (a bad start, a pushed car) only must
    not come closer."""
    count, samples = paths.shape[:2]
    poses = paths.reshape(-1, 3)
    here = poses[:1]
    why: list[str | None] = [None] * count

    def blame(blocked: np.ndarray, reason) -> None:
        for k in np.flatnonzero(blocked):
            if why[k] is None:
                why[k] = reason(k) if callable(reason) else reason

    # Only what these paths could come too near matters. No point of the body moves farther than
    # `shift`; a path may close at most half of a free gap, so what is over twice that away is safe.
    half_diagonal = math.hypot(footprint.length, footprint.width) / 2
    turn = np.abs(np.mod(poses[:, 2] - here[0, 2] + math.pi, TWO_PI) - math.pi).max()
    shift = np.hypot(poses[:, 0], poses[:, 1]).max() + half_diagonal * turn
    cars = np.array([(n.x, n.y, n.yaw) for n in seen.neighbours]).reshape(-1, 3)
    cars = cars[np.hypot(cars[:, 0], cars[:, 1]) < 2 * shift + safety.body_gap + 2 * half_diagonal]
    if len(cars):
        normals, reach_now, gap = footprint.dividing_lines(here[0], cars)
        limit = reach_now + (gap - safety.body_gap) / 2   # body_gap / 2 short of halfway
        across = np.einsum("pkd,od->pko", footprint.corners(poses), normals).max(axis=1)   # poses x cars
        over = across.reshape(count, samples, -1).max(axis=1) - limit                        # steps x cars
        close = gap < safety.body_gap
        if close.any():  # already too close (a fit off, a push): only the gap to where it stands must not shrink
            kept = footprint.gaps(poses, cars[close]).reshape(count, samples, -1)
            over[:, close] = kept[0, 0] - kept.min(axis=1)
        worst = np.argmax(over, axis=1)
        blame(over.max(axis=1) > 1e-9, lambda k: f"a car {np.hypot(*cars[worst[k], :2]):.1f} m away")
    returns = returns[np.hypot(returns[:, 0], returns[:, 1]) < 2 * shift + safety.point_gap + half_diagonal]
    if len(returns):
        # Returns within this car's own outline are its own (cables, the mount): left out. Any other
        # that is not on a wall may be a car the detector missed, stepping too: the same half gap.
        now = footprint.distance(returns, here)[0]
        outside = now > 0
        on_wall = np.zeros(len(returns), dtype=bool)
        for wall in seen.walls:
            on_wall |= returns @ np.array(_WALL_NORMALS[wall.side]) > wall.distance - WALL_BAND
        now = now[outside]
        needed = np.minimum(now, np.where(on_wall[outside], safety.point_gap,
                                          safety.point_gap + (now - safety.point_gap) / 2))
        near = footprint.distance(returns[outside], poses).reshape(count, samples, -1).min(axis=1)
        blame((near < needed).any(axis=1), "something the lidar sees")
    # Each step's corners along its path in one row: one maximum per step over all of them costs a
    # fraction of one per pose over its four corners, and it is the same (a maximum of maxima).
    corners = footprint.corners(poses).reshape(count, samples * 4, 2)
    for wall in seen.walls:
        toward = corners @ np.array(_WALL_NORMALS[wall.side])  # steps x (poses x corners)
        blame(toward.max(axis=1) > max(wall.distance - safety.wall_gap, toward[0, :4].max()), f"the {wall.side} wall")
    if seen.column is not None:
        away = np.hypot(poses[:, 0] - seen.column[0], poses[:, 1] - seen.column[1]).reshape(count, samples)
        blame(away.min(axis=1) < min(safety.column_clearance, away[0, 0]), "the column")
    return why


# ---- continuous motion ------------------------------------------------------------------------
# In continuous mode (controller.mode) a car plans on every scan while it moves, and drives each plan
# only until the next one. Its step was checked clear as a path from where its scan saw it, so
# whatever comes next (a late scan, a stop, a lost lidar) it must be able to stop on that path: what
# it drove since the scan began, what it drives until the plan runs out and its stopping distance
# together stay within the step's length. A car that could not stop within it slows first.
# The others' plans, meanwhile, saw it where it was up to a scan and a plan ago: each car keeps half
# of what it drives in that time farther from the dividing lines (`Cruise.margin`), so that the two
# lines of a pair, drawn at different instants, still leave body_gap between the cars.
CRUISE_RISE = 1.0  # m/s^2: how fast the commanded speed may rise; what bounds a car's speed for the margin
AT_REST = 0.02  # m/s: a car this slow stands still for a whole step's start (stops within 5 mm)


class SpeedBound:
    """An upper bound of a car's speed (m/s) from the speeds commanded: the body follows its command
    with the bicycle model's first-order lag (`time_constant`), never faster than it."""

    def __init__(self, time_constant: float):
        self.time_constant = time_constant
        self._marks: list[tuple[float, float, float]] = [(-math.inf, 0.0, 0.0)]  # (t, |command|, bound at t)

    def command(self, t: float, speed: float) -> None:
        self._marks = [*self._marks[-15:], (t, abs(speed), self.at(t))]  # a few scans' worth is enough

    def _mark(self, t: float) -> tuple[float, float, float]:
        """The command in force at `t`: (when, |command|, the bound then)."""
        return next((m for m in reversed(self._marks) if m[0] <= t), self._marks[0])

    def at(self, t: float) -> float:
        t0, commanded, bound = self._mark(t)
        return commanded + (bound - commanded) * math.exp(-max(0.0, t - t0) / self.time_constant)

    def distance(self, since: float, until: float) -> float:
        """How far (m) the car drives over [since, until] at the bound's speed: the first-order lag's
        exponentials integrated between the commands."""
        times = [since] + [t for t, _, _ in self._marks if since < t < until] + [until]
        total = 0.0
        for a, b in zip(times, times[1:]):
            commanded, start = self._mark(a)[1], self.at(a)
            total += commanded * (b - a) + (start - commanded) * self.time_constant * (
                1.0 - math.exp(-(b - a) / self.time_constant))
        return total

    def fastest(self, since: float, until: float) -> float:
        """The bound's highest over [since, until]: at either end, or where a command changed it."""
        return max([self.at(since), self.at(until)] + [b for t, _, b in self._marks if since < t <= until])


@dataclass(frozen=True)
class Cruise:
    """How fast a car in continuous mode may go on its next plan, before the plan is made."""

    speed: float    # m/s: the commanded speed's limit (its rise limited by CRUISE_RISE)
    margin: float   # m this car keeps beyond body_gap / 2 from the dividing lines (half what it may drive
                    # between another car's seeing it and this plan's end)
    horizon: float  # s a plan is driven at most: the next plan is due by then

    @classmethod
    def ahead(cls, bound: SpeedBound, now: float, scan_start: float, wanted: float, horizon: float) -> Cruise:
        period = now - scan_start  # the scan and the plan
        speed = min(wanted, bound.at(now) + CRUISE_RISE * period)
        # A car at rest may drive a whole step at `wanted` instead (a landing, giving way): the others
        # go on planning every scan meanwhile, so the same window counts, at that speed.
        setting_off = wanted if bound.at(now) < AT_REST else speed
        fastest = max(setting_off, bound.fastest(now - period - horizon, now))
        return cls(speed, fastest * (period + horizon) / 2, horizon)

    def drive(self, length: float, bound: SpeedBound, now: float, scan_start: float) -> tuple[float, float]:
        """The speed (m/s, >= 0) and for how long (s) the car drives a step whose path from where the scan
        saw it is clear for `length` m; (0, 0): stop now, on the path the last plan checked (stopping
        anywhere on it was part of that check)."""
        tau = bound.time_constant
        free = length - bound.fastest(scan_start, now) * (now - scan_start)  # what is left of the path
        speed = min(self.speed, max(0.0, free / (self.horizon + tau)))
        fastest = max(speed, bound.at(now))  # a car slowing down still goes faster than its command
        duration = min(self.horizon, free / fastest - tau) if fastest > 0 else 0.0
        return (speed, duration) if speed > 0 and duration > 0 else (0.0, 0.0)
