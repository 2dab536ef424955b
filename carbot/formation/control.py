"""One planning step of one agent: paper eqs. (10)-(12), made safe and robust.

The agent knows only the relative positions of the neighbours it sees and
assumes they stand still while it moves. Three rules go beyond the paper
(docs/design.md §2 leaves them open); the last two can be switched off to compare:

- Safe step: a step is at most half of the free distance (r - r_d) to the
  nearest neighbour. When every agent obeys that cap, two agents that step at
  once still stay farther apart than r_d (triangle inequality): no
  communication needed. Always on.
- Line search (`line_search`): the direction is the one of steepest descent of
  D (the best of K directions for a short probe step), and the step along it is
  halved until D falls, down to standing still. The paper's literal rule (the
  best direction for the full step of the speed law) overshoots near the goal.
- Cohesion (`cohesion`): no step takes the farthest neighbour beyond the
  formation's reach (its largest distance between two places) or, if it
  already is, farther still. Far neighbours are narrow peaks whose widths
  barely change with distance, so D alone lets groups drift apart.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Literal

import numpy as np

from carbot.angles import TWO_PI, wrap
from carbot.formation.assign import Assignment, assign
from carbot.formation.params import Params
from carbot.formation.shape import Targets
from carbot.formation.view import costs_of_configurations

Dynamics = Literal["single", "double"]

# Keep the safe step strictly inside its guarantee despite rounding.
_SAFETY_MARGIN = 0.999
# Line search: the step is halved this many times before the agent stands still.
_HALVING_FACTORS = 0.5 ** np.arange(7)
# Length of the probe step that finds the steepest-descent direction (m).
_PROBE = 0.05
# Spacing of the finite-difference stencil for D's gradient and Hessian (m), and its
# points: the agent's own displacements at which D is evaluated, centre first.
_STENCIL = 1e-3
_STENCIL_OFFSETS = np.array([[0, 0], [1, 0], [-1, 0], [0, 1], [0, -1], [1, 1], [-1, -1]])


@dataclass(frozen=True)
class Motion:
    """An agent's velocity in polar form, global frame."""

    speed: float = 0.0       # q_r, m/s, never negative
    direction: float = 0.0   # q_theta, rad
    steered: bool = False    # a car: even at rest it sets off only near `direction`, its heading


@dataclass(frozen=True)
class Plan:
    target: int | None       # index of the target view this agent goes for (None: escaping)
    cost: float | None       # D to that target now
    predicted_cost: float | None  # D after the step, others assumed still
    speed: float             # m/s
    direction: float         # rad, global frame
    mode: str                # "move", "hold" (no step helps), "escape" (a neighbour within r_d)
    step_time: float

    @property
    def displacement(self) -> np.ndarray:
        return _unit(np.array([self.direction]))[0] * self.speed * self.step_time

    @property
    def motion(self) -> Motion:
        return Motion(self.speed, self.direction)


def radial_speed(cost: float, params: Params) -> float:
    """The speed law (11): u_r = v D / (10 delta + D)."""
    return params.speed * cost / (10.0 * params.delta + cost)


def plan_step(relative_positions, targets: Targets, params: Params, dynamics: Dynamics = "single",
              motion: Motion = Motion(), sensing_radius: float | None = None, *,
              chosen: Assignment | None = None, shortest: float = 0.0) -> Plan:
    """Choose this step's target, direction and speed.

    `relative_positions`: the neighbours seen (M x 2, global frame, metres).
    `targets`: from `Formation.targets(params)`. `motion`: the agent's current
    velocity, which limits the double integrator's turn and acceleration.
    `sensing_radius`: how far the agent sees, if limited (unseen agents are at
    least that far away, which bounds the safe step). `chosen`: `assign` of these very positions,
    if the caller has it already. `shortest` (m): a caller that takes a step shorter than this
    for none gets "hold" when every step allowed is that short, before any direction is sought.
    """
    rel = np.asarray(relative_positions, dtype=float).reshape(-1, 2)
    if not np.isfinite(rel).all():
        raise ValueError("relative positions must be finite numbers")
    dist = np.hypot(rel[:, 0], rel[:, 1]).tolist()  # a few: Python's min and max cost less than numpy's
    closest, farthest_now = (min(dist), max(dist)) if dist else (np.inf, None)
    if closest <= params.r_d:
        return _escape(rel, params)

    if chosen is None:
        chosen = assign(rel, targets, params)
    target = targets.views[chosen.target]
    # Unseen agents are at least the sensing radius away.
    nearest = min(closest, sensing_radius or np.inf)
    # D here and around here, by the same formula as every candidate, so comparisons are exact;
    # the stencil shrinks so that it never reaches a neighbour's r_d. All of it in one batch (its
    # centre, rel - 0.0, is rel), though the rest is needed only if the agent moves: cheaper than two.
    spacing = min(_STENCIL, (nearest - params.r_d) / 4.0)
    offsets = _STENCIL_OFFSETS if params.line_search else _STENCIL_OFFSETS[:1]
    stencil = costs_of_configurations(rel[None] - spacing * offsets[:, None, :], target, params)
    now = float(stencil[0])
    safe = (nearest - params.r_d) / 2.0 * _SAFETY_MARGIN / params.step_time
    wanted = radial_speed(now, params)
    lo = 0.0
    directions, unit = _candidates(params.candidates)
    if dynamics == "double":
        # Eq. (12): the speed of (11) with its change limited to accel_limit either way (braking
        # harder only for the safe step); a moving agent turns by at most turn_limit, one at
        # rest may set off in any direction unless it is steered (a car cannot turn in place).
        slowest = max(0.0, motion.speed - params.accel_limit)
        wanted = min(max(wanted, slowest), motion.speed + params.accel_limit)
        lo = min(slowest, safe)
        if motion.speed > 0.0 or motion.steered:
            near_heading = np.abs(wrap(directions - motion.direction)) <= params.turn_limit
            directions = np.append(directions[near_heading], motion.direction % TWO_PI)
            unit = _unit(directions)
    hi = min(wanted, safe)
    if not hi > 0.0 or hi * params.step_time < shortest:
        return Plan(chosen.target, now, now, 0.0, motion.direction, "hold", params.step_time)

    farthest = None
    if params.cohesion and farthest_now is not None:
        farthest = max(farthest_now, targets.reach)
        if farthest_now + hi * params.step_time <= farthest:
            farthest = None  # no step this short can break cohesion
    if params.line_search:
        probed = _modelled_costs(stencil, spacing, unit, min(hi, _PROBE / params.step_time))
    else:  # the paper's rule: every candidate direction evaluated for the full step
        probed = _costs_after(rel, directions, np.full(len(directions), hi), target, params)
    if farthest is not None:
        probed[~_cohesive(rel, unit, hi, params, farthest)] = np.inf
    if not np.isfinite(probed).any():
        return Plan(chosen.target, now, now, lo, motion.direction, "hold" if lo == 0.0 else "move",
                    params.step_time)
    best = int(probed.argmin())
    direction = float(directions[best])
    if not params.line_search:
        return Plan(chosen.target, now, float(probed[best]), hi, direction, "move", params.step_time)

    speeds = hi * _HALVING_FACTORS
    speeds = np.append(speeds[speeds > lo], lo) if lo > 0.0 else speeds
    along = _unit(np.array([direction]))  # one direction for every speed
    tried = costs_of_configurations(_moved(rel, along, speeds, params), target, params)
    if farthest is not None:
        tried[~_cohesive(rel, along, speeds, params, farthest)] = np.inf
    pick = int(tried.argmin())
    speed, predicted = float(speeds[pick]), float(tried[pick])
    if lo == 0.0 and not predicted < now:  # standing still is allowed: it wins unless a step lowers D
        speed, predicted = 0.0, now
    return Plan(chosen.target, now, predicted, speed, direction, "move" if speed > 0.0 else "hold", params.step_time)


def _unit(directions: np.ndarray) -> np.ndarray:
    unit = np.empty((len(directions), 2))  # filled column by column: cheaper than np.stack for a few
    unit[:, 0] = np.cos(directions)
    unit[:, 1] = np.sin(directions)
    return unit


@functools.lru_cache(maxsize=8)
def _candidates(count: int) -> tuple[np.ndarray, np.ndarray]:
    """The K candidate directions (rad) and their unit vectors (K x 2), read-only: the same every step."""
    directions = np.arange(count) * (TWO_PI / count)
    unit = _unit(directions)
    directions.setflags(write=False)
    unit.setflags(write=False)
    return directions, unit


def _moved(rel, unit, speeds, params: Params) -> np.ndarray:
    """The neighbours' relative positions after each step along `unit` (C x 2, or 1 x 2 for all): C x M x 2."""
    return rel[None, :, :] - (speeds * params.step_time)[:, None, None] * unit[:, None, :]


def _costs_after(rel, directions, speeds, target, params: Params) -> np.ndarray:
    """D after moving speed*T_s along each direction, the neighbours standing still."""
    return costs_of_configurations(_moved(rel, _unit(directions), speeds, params), target, params)


def _cohesive(rel, unit, speeds, params: Params, farthest: float) -> np.ndarray:
    """Which steps (along `unit`: C x 2 or one for all, at `speeds`: C or one for all) keep every neighbour within
    `farthest`: |rel_j - s u|^2 <= farthest^2 for all j."""
    s = np.reshape(speeds * params.step_time, (-1, 1))
    sq = (rel[:, 0] ** 2 + rel[:, 1] ** 2) - 2.0 * s * (unit @ rel.T) + s**2
    # The farthest neighbour of each step, column by column: numpy's reduction along rows this short
    # costs several times as much.
    return functools.reduce(np.maximum, sq.T) <= farthest**2


def _modelled_costs(stencil, h, unit, length) -> np.ndarray:
    """D after a short step along each direction, from the gradient and Hessian of D.

    Seven exact evaluations (the finite-difference stencil) replace one per
    candidate direction: for a probe step this short the quadratic model is
    exact to third order, and the line search then evaluates D exactly.
    """
    now, dxp, dxm, dyp, dym, dpp, dmm = stencil.tolist()  # Python floats: the same arithmetic, cheaper
    gradient = np.array([dxp - dxm, dyp - dym]) / (2 * h)
    hxx = (dxp - 2 * now + dxm) / h**2
    hyy = (dyp - 2 * now + dym) / h**2
    hxy = (dpp - dxp - dyp + 2 * now - dxm - dym + dmm) / (2 * h**2)
    u = unit  # the candidate directions' unit vectors (C x 2)
    curvature = hxx * u[:, 0] ** 2 + 2 * hxy * u[:, 0] * u[:, 1] + hyy * u[:, 1] ** 2
    return now + length * (u @ gradient) + 0.5 * length**2 * curvature


def _escape(rel: np.ndarray, params: Params) -> Plan:
    """A neighbour is within r_d: the view is undefined, so step to widen the closest gap."""
    directions = np.arange(params.candidates) * (TWO_PI / params.candidates)
    moved = rel[None, :, :] - params.r_s * _unit(directions)[:, None, :]
    clearance = np.hypot(moved[..., 0], moved[..., 1]).min(axis=1)
    best = float(directions[int(np.argmax(clearance))])
    return Plan(None, None, None, params.r_s / params.step_time, best, "escape", params.step_time)
