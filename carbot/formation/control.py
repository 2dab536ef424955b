"""One planning step of one agent: paper eqs. (10)-(12), made safe and robust.

The agent knows only the relative positions of the neighbours it sees and
assumes they stand still while it moves. Three rules beyond the paper, each
switchable for comparison (DESIGN.md 2 leaves them open):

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

from dataclasses import dataclass
from typing import Literal

import numpy as np

from carbot.angles import TWO_PI, wrap
from carbot.formation.assign import assign
from carbot.formation.params import Params
from carbot.formation.shape import Targets
from carbot.formation.view import costs_of_configurations

Dynamics = Literal["single", "double"]

# Keep the safe step strictly inside its guarantee despite rounding.
_SAFETY_MARGIN = 0.999
# Line search: the step is halved this many times before the agent stands still.
_HALVINGS = 6
# Length of the probe step that finds the steepest-descent direction (m).
_PROBE = 0.05


@dataclass(frozen=True)
class Motion:
    """An agent's velocity in polar form, global frame."""

    speed: float = 0.0       # q_r, m/s, never negative
    direction: float = 0.0   # q_theta, rad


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
              motion: Motion = Motion(), sensing_radius: float | None = None) -> Plan:
    """Choose this step's target, direction and speed.

    `relative_positions`: the neighbours seen (M x 2, global frame, metres).
    `targets`: from `Formation.targets(params)`. `motion`: the agent's current
    velocity, which limits the double integrator's turn and acceleration.
    `sensing_radius`: how far the agent sees, if limited (unseen agents are at
    least that far away, which bounds the safe step).
    """
    rel = np.asarray(relative_positions, dtype=float).reshape(-1, 2)
    dist = np.hypot(rel[:, 0], rel[:, 1])
    if dist.size and dist.min() <= params.r_d:
        return _escape(rel, params)

    chosen = assign(rel, targets, params)
    target = targets.views[chosen.target]
    now = float(chosen.costs[chosen.target])

    # Unseen agents are at least the sensing radius away.
    nearest = min(dist.min() if dist.size else np.inf, sensing_radius or np.inf)
    hi = min(radial_speed(now, params), (nearest - params.r_d) / 2.0 * _SAFETY_MARGIN / params.step_time)
    lo = 0.0
    directions = np.arange(params.candidates) * (TWO_PI / params.candidates)
    if dynamics == "double" and motion.speed > 0.0:
        # Eq. (12): only directions within the turn limit; the speed changes by at most accel_limit.
        near_heading = np.abs(wrap(directions - motion.direction)) <= params.turn_limit
        directions = np.append(directions[near_heading], motion.direction % TWO_PI)
        hi = min(hi, motion.speed + params.accel_limit)
        lo = min(max(0.0, motion.speed - params.accel_limit), hi)
    if not hi > 0.0:
        return Plan(chosen.target, now, now, 0.0, motion.direction, "hold", params.step_time)

    farthest = max(dist.max(), targets.reach) if (params.cohesion and dist.size) else None
    probe = min(hi, _PROBE / params.step_time) if params.line_search else hi
    probed = _costs_after(rel, directions, np.full(len(directions), probe), target, params, farthest)
    if not np.isfinite(probed).any():
        return Plan(chosen.target, now, now, lo, motion.direction, "hold" if lo == 0.0 else "move",
                    params.step_time)
    direction = float(directions[int(np.argmin(probed))])
    if not params.line_search:
        predicted = _costs_after(rel, np.array([direction]), np.array([hi]), target, params, None)[0]
        return Plan(chosen.target, now, float(predicted), hi, direction, "move", params.step_time)

    speeds = np.unique(np.clip(hi * 0.5 ** np.arange(_HALVINGS + 1), lo, hi))
    speeds = speeds[speeds > 0.0]
    tried = _costs_after(rel, np.full(len(speeds), direction), speeds, target, params, farthest)
    if lo == 0.0:  # standing still is allowed, and is the choice when no step lowers D
        speeds, tried = np.append(speeds, 0.0), np.append(tried, now)
    pick = int(np.argmin(tried))
    speed = float(speeds[pick])
    return Plan(chosen.target, now, float(tried[pick]), speed, direction,
                "move" if speed > 0.0 else "hold", params.step_time)


def _unit(directions: np.ndarray) -> np.ndarray:
    return np.stack([np.cos(directions), np.sin(directions)], axis=1)


def _costs_after(rel, directions, speeds, target, params: Params, farthest: float | None) -> np.ndarray:
    """D after moving speed*T_s along each direction, the neighbours standing still.

    Steps that break cohesion (a neighbour beyond `farthest`) get +inf, and are
    never evaluated: only the finite entries are computed.
    """
    moved = rel[None, :, :] - (speeds * params.step_time)[:, None, None] * _unit(directions)[:, None, :]
    out = np.full(len(directions), np.inf)
    ok = np.ones(len(directions), dtype=bool)
    if farthest is not None:
        ok = np.hypot(moved[..., 0], moved[..., 1]).max(axis=1) <= farthest
    out[ok] = costs_of_configurations(moved[ok], target, params)
    return out


def _escape(rel: np.ndarray, params: Params) -> Plan:
    """A neighbour is within r_d: the view is undefined, so step to widen the closest gap."""
    directions = np.arange(params.candidates) * (TWO_PI / params.candidates)
    moved = rel[None, :, :] - params.r_s * _unit(directions)[:, None, :]
    clearance = np.hypot(moved[..., 0], moved[..., 1]).min(axis=1)
    best = float(directions[int(np.argmax(clearance))])
    return Plan(None, None, None, params.r_s / params.step_time, best, "escape", params.step_time)
