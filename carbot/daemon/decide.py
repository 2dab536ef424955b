"""One perception in, the step this car drives out: the paper's planner on a car.

The paper's rule (10) picks, among K directions, the move whose predicted
view is closest to the target's. A car cannot move in any direction, so here
the candidates are the moves it can make: arcs across its steering lock
(the paper's angular limit, ±0.35 rad), forward and, where the ESC allows,
backwards, as long as the speed law (11) allows (its change per step limited
as in the double integrator (12)) and shorter. The target is chosen as in the
formation library (`assign`), the others are assumed still, every arc is
checked for clearance, and the clear arc with the lowest predicted D is
driven, if it lowers D. If none does while D still falls in some direction
(the car faces away from its place and cannot reverse), the car turns: the
clear arc that leaves it facing most nearly that way.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Literal

import numpy as np

from carbot.daemon.config import ControllerConfig, SafetyConfig
from carbot.daemon.motion import CarStep, arcs, obstruction, path
from carbot.angles import wrap
from carbot.formation import Params, Targets, assign, plan_step, radial_speed
from carbot.formation.view import CollisionError, costs_of_configurations, view
from carbot.perception import Perception
from carbot.world.bicycle import Bicycle

Kind = Literal["step", "turn", "converged", "blocked"]

REVERSE_PENALTY = 1.02  # reversing must be a little better than going forward to be chosen


@dataclass(frozen=True)
class Decision:
    kind: Kind
    target: int | None          # the place this car goes for
    cost: float | None          # D to it now
    predicted_cost: float | None  # D after the step, the others assumed still
    speed: float                # the speed law's speed for this step (m/s): the double integrator's state
    step: CarStep | None
    reason: str                 # why, in words
    relative: np.ndarray        # the neighbours planned with (M x 2, global frame)
    costs: np.ndarray | None = None  # D to every target


def decide(seen: Perception, returns: np.ndarray, targets: Targets, params: Params, speed: float,
           converged: bool, controller: ControllerConfig, safety: SafetyConfig, bicycle: Bicycle,
           reverse: bool) -> Decision:
    """The step for this perception (which must be ok). `returns`: the scan's points (relative,
    global frame); `speed`: the last step's speed (the double integrator's state); `converged`:
    whether the car was holding in its place; `reverse`: whether the car may reverse."""
    rel = np.array([(n.x, n.y) for n in seen.neighbours], dtype=float).reshape(-1, 2)
    try:
        chosen = assign(rel, targets, params)
    except CollisionError:
        return Decision("blocked", None, None, None, 0.0, None, "a car within r_d: no view", rel)
    cost = float(chosen.costs[chosen.target])
    return dataclasses.replace(_decide(chosen, cost, rel, seen, returns, targets, params, speed, converged,
                                       controller, safety, bicycle, reverse), costs=chosen.costs)


def _decide(chosen, cost, rel, seen, returns, targets, params, speed, converged, controller, safety, bicycle,
            reverse) -> Decision:
    """The decision once the place is chosen (`decide` adds every target's D to it)."""
    # Hysteresis: a car in its place stays there until its cost clearly rises again.
    threshold = params.delta * (controller.resume_factor if converged else 1.0)
    if cost < threshold:
        return Decision("converged", chosen.target, cost, cost, 0.0, None, f"D < {threshold:g}", rel)

    wanted = min(radial_speed(cost, params), speed + params.accel_limit)
    length = min(wanted * params.step_time, controller.max_step)
    if length < controller.min_step:
        return Decision("blocked", chosen.target, cost, cost, wanted, None, "the speed law asks for no step", rel)
    heading = float(seen.heading)
    candidates = arcs(bicycle, heading, length, reverse)
    if len(rel):  # the view is not defined within r_d of a car: such arcs are out anyway
        candidates = [c for c in candidates
                      if np.hypot(rel[:, 0] - c.end.x, rel[:, 1] - c.end.y).min() > params.r_d * 1.01]
    if not candidates:
        return Decision("blocked", chosen.target, cost, cost, 0.0, None, "boxed in by cars", rel)
    ends = np.array([(c.end.x, c.end.y) for c in candidates])
    predicted = costs_of_configurations(rel[None] - ends[:, None, :], targets.views[chosen.target], params)
    predicted = predicted * np.where([c.distance < 0 for c in candidates], REVERSE_PENALTY, 1.0)
    blocked = "no step lowers D"
    for k in np.argsort(predicted):
        if not predicted[k] < cost:
            break
        why = obstruction(path(bicycle, heading, candidates[k]), seen, returns, safety)
        if why is None:
            step = candidates[k]
            return Decision("step", chosen.target, cost, float(predicted[k]), wanted * step.length / length,
                            step, "towards its place", rel)
        blocked = f"the steps that lower D are blocked by {why}"
    turn = None
    if cost > controller.turn_above:
        turn = _turn(rel, targets, params, seen, returns, safety, bicycle, heading, candidates)
    if turn is not None:
        k, direction = turn
        return Decision("turn", chosen.target, cost, float(predicted[k]), 0.0, candidates[k],
                        f"{blocked}: turning towards {np.degrees(direction):.0f}°", rel)
    return Decision("blocked", chosen.target, cost, cost, 0.0, None, blocked, rel)


def _turn(rel, targets, params, seen, returns, safety, bicycle, heading, candidates) -> tuple[int, float] | None:
    """No arc lowers D, yet D falls in some direction (the car faces away from its place): the
    clear arc that leaves the car facing most nearly that way (its index), and the direction."""
    free = plan_step(rel, targets, params, "single", sensing_radius=targets.sensing_radius)
    if free.mode != "move":
        return None
    order = sorted(range(len(candidates)),
                   key=lambda k: (abs(wrap(free.direction - candidates[k].end.yaw)), -candidates[k].length))
    for k in order:
        if obstruction(path(bicycle, heading, candidates[k]), seen, returns, safety) is None:
            return k, free.direction
    return None


def own_view(decision: Decision, params: Params) -> np.ndarray | None:
    """The view psi this decision was planned on (for telemetry); None with a neighbour within r_d."""
    try:
        return view(decision.relative, params)
    except CollisionError:
        return None
