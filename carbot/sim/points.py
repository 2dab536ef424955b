"""Point-agent simulation of the formation algorithm (paper section 4).

Every agent plans from nothing but the relative positions of the agents it
sees; all agents then move at once. The simulator alone knows the true
positions, to measure what happened.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from carbot.formation import Formation, Motion, Params, Targets, converged, cost_matrix, plan_step, shape_error, view
from carbot.formation.control import Dynamics

SHAPE_TOLERANCE = 0.10  # metres: a trial succeeds only if the shape is held this well


@dataclass
class SimResult:
    positions: np.ndarray          # (T + 1) x N x 2, true positions, metres
    speeds: np.ndarray             # T x N
    costs: np.ndarray              # T x N, D to each agent's own target before its step
    targets: np.ndarray            # T x N, index of each agent's target (-1 while escaping)
    success_iteration: int | None  # first iteration after which the formation was held
    min_distance: float            # smallest distance between two agents over the run
    final_costs: np.ndarray        # N: D of each agent to the target it holds at the end
    final_assignment: list[int]    # the permutation of Definition 2.3 at the end
    shape_error: float             # final RMS distance to the formation, metres
    collisions: int                # iterations in which some pair was within r_d
    modes: dict[str, int] = field(default_factory=dict)

    @property
    def converged(self) -> bool:
        return self.success_iteration is not None

    def summary(self) -> dict:
        return {
            "converged": self.converged,
            "iterations": self.success_iteration,
            "iterations_run": int(len(self.speeds)),
            "final_D": [round(float(c), 6) for c in self.final_costs],
            "assignment": self.final_assignment,
            "min_distance": round(self.min_distance, 4),
            "shape_error": round(self.shape_error, 4),
            "collisions": self.collisions,
            "modes": self.modes,
        }


def random_start(count: int, side: float, min_spacing: float, rng: np.random.Generator,
                 attempts: int = 10000) -> np.ndarray:
    """`count` points uniform in a side x side square, no two closer than min_spacing."""
    points: list[np.ndarray] = []
    for _ in range(attempts):
        p = rng.uniform(0.0, side, size=2)
        if all(np.hypot(*(p - q)) >= min_spacing for q in points):
            points.append(p)
            if len(points) == count:
                return np.array(points)
    raise ValueError(f"cannot place {count} agents {min_spacing} m apart in a {side} m square")


def neighbours_of(positions: np.ndarray, i: int, sensing_radius: float | None) -> np.ndarray:
    """What agent i senses: the others' positions relative to its own, within its range."""
    rel = np.delete(positions, i, axis=0) - positions[i]
    if sensing_radius is not None:
        rel = rel[np.hypot(rel[:, 0], rel[:, 1]) <= sensing_radius]
    return rel


def simulate(formation: Formation, params: Params, start, dynamics: Dynamics = "single",
             iterations: int = 300, stop_on_success: bool = True) -> SimResult:
    targets = formation.targets(params)
    radius = targets.sensing_radius
    pos = np.array(start, dtype=float)
    count = len(pos)
    motions = [Motion() for _ in range(count)]
    history, speeds, costs, chosen = [pos.copy()], [], [], []
    modes: dict[str, int] = {}
    success = None
    collisions = 0
    min_distance = _min_pair_distance(pos)
    for k in range(iterations):
        plans = [plan_step(neighbours_of(pos, i, radius), targets, params, dynamics, motions[i])
                 for i in range(count)]
        for p in plans:
            modes[p.mode] = modes.get(p.mode, 0) + 1
        speeds.append([p.speed for p in plans])
        costs.append([np.nan if p.cost is None else p.cost for p in plans])
        chosen.append([-1 if p.target is None else p.target for p in plans])
        pos = pos + np.array([p.displacement for p in plans])
        motions = [p.motion for p in plans]
        history.append(pos.copy())
        gap = _min_pair_distance(pos)
        min_distance = min(min_distance, gap)
        collisions += int(gap <= params.r_d)
        if success is None and _holds(pos, formation, targets, params):
            success = k + 1
            if stop_on_success:
                break
    final = _true_costs(pos, targets, params)
    rows, cols = _best_assignment(final)
    return SimResult(
        positions=np.array(history), speeds=np.array(speeds), costs=np.array(costs),
        targets=np.array(chosen), success_iteration=success, min_distance=float(min_distance),
        final_costs=final[rows, cols], final_assignment=[int(c) for c in cols],
        shape_error=shape_error(pos, formation.positions), collisions=collisions, modes=modes)


def _holds(pos, formation, targets, params) -> bool:
    """Success: Definition 2.3 with the true views, and the shape within SHAPE_TOLERANCE."""
    if shape_error(pos, formation.positions) > SHAPE_TOLERANCE:
        return False
    if _min_pair_distance(pos) <= params.r_d:
        return False
    return converged(_true_costs(pos, targets, params), params.delta)


def _true_costs(pos, targets: Targets, params) -> np.ndarray:
    if _min_pair_distance(pos) <= params.r_d:
        return np.full((len(pos), len(targets)), np.inf)
    views = np.stack([view(neighbours_of(pos, i, targets.sensing_radius), params) for i in range(len(pos))])
    return cost_matrix(views, targets.views, params)


def _best_assignment(costs):
    finite = np.where(np.isfinite(costs), costs, 1e300)
    return linear_sum_assignment(finite)


def _min_pair_distance(pos: np.ndarray) -> float:
    diff = pos[:, None, :] - pos[None, :, :]
    dist = np.hypot(diff[..., 0], diff[..., 1])
    np.fill_diagonal(dist, np.inf)
    return float(dist.min())
