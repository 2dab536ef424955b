"""Point-agent simulation of the formation algorithm (paper section 4).

Every agent plans from nothing but the relative positions of the agents it
sees; all agents then move at once. The simulator alone knows the true
positions, to measure what happened.
"""

from __future__ import annotations

from dataclasses import dataclass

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
    final_costs: np.ndarray        # N: D of each agent to the target it holds at the end (empty after a collision)
    final_assignment: list[int]    # the permutation of Definition 2.3 at the end (empty after a collision)
    shape_error: float             # final RMS distance to the formation, metres
    collisions: int                # iterations in which some pair was within r_d
    modes: dict[str, int]          # how often plans were "move", "hold", "escape"
    definition_iteration: int | None       # first iteration at which Definition 2.3 alone held
    shape_error_at_definition: float | None  # the shape error then: how much delta alone says
    stalled: bool                  # ended early because no agent moved any more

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
            "definition_2_3_iteration": self.definition_iteration,
            "shape_error_at_definition_2_3": (None if self.shape_error_at_definition is None
                                              else round(self.shape_error_at_definition, 4)),
            "stalled": self.stalled,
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


@dataclass(frozen=True)
class Sensing:
    """Who sees whom: a range limit, and pairs of agents that never see each other.

    The pairs reproduce the paper's T experiment, where visibility between
    certain agents was imposed; the agents are not told their index.
    """

    radius: float | None = None
    hidden_pairs: tuple[tuple[int, int], ...] = ()

    def neighbours(self, positions: np.ndarray, i: int) -> np.ndarray:
        """What agent i senses: the others' positions relative to its own."""
        seen = np.ones(len(positions), dtype=bool)
        seen[i] = False
        for a, b in self.hidden_pairs:
            if i in (a, b):
                seen[b if i == a else a] = False
        rel = positions[seen] - positions[i]
        if self.radius is not None:
            rel = rel[np.hypot(rel[:, 0], rel[:, 1]) <= self.radius]
        return rel


def simulate(formation: Formation, params: Params, start, dynamics: Dynamics = "single",
             iterations: int = 300, sensing: Sensing = Sensing(), stop_on_success: bool = True) -> SimResult:
    targets = formation.targets(params)
    pos = np.array(start, dtype=float)
    count = len(pos)
    motions = [Motion() for _ in range(count)]
    history, speeds, costs, chosen = [pos.copy()], [], [], []
    modes: dict[str, int] = {}
    success = first_definition = None
    shape_at_definition = None
    stalled = False
    collisions = 0
    min_distance = _min_pair_distance(pos)
    for k in range(iterations):
        plans = [plan_step(sensing.neighbours(pos, i), targets, params, dynamics, motions[i], sensing.radius)
                 for i in range(count)]
        for p in plans:
            modes[p.mode] = modes.get(p.mode, 0) + 1
        speeds.append([p.speed for p in plans])
        costs.append([np.nan if p.cost is None else p.cost for p in plans])
        chosen.append([-1 if p.target is None else p.target for p in plans])
        pos = pos + np.array([p.displacement for p in plans])
        previous, motions = motions, [p.motion for p in plans]
        history.append(pos.copy())
        gap = _min_pair_distance(pos)
        min_distance = min(min_distance, gap)
        if gap <= params.r_d:
            collisions += 1
        elif converged(_true_costs(pos, targets, params, sensing), params.delta):
            shape = shape_error(pos, formation.positions)
            if first_definition is None:
                first_definition, shape_at_definition = k + 1, shape
            if success is None and shape <= SHAPE_TOLERANCE:
                success = k + 1
        if success is not None and stop_on_success:
            break
        if all(p.speed == 0.0 for p in plans) and all(m.speed == 0.0 for m in previous):
            stalled = True  # nobody moved, nor will: the same state gives the same plans
            break
    if _min_pair_distance(pos) > params.r_d:
        final = _true_costs(pos, targets, params, sensing)
        rows, cols = linear_sum_assignment(final)
        final_costs, final_assignment = final[rows, cols], [int(c) for c in cols]
    else:  # views do not exist inside r_d
        final_costs, final_assignment = np.array([]), []
    return SimResult(
        positions=np.array(history), speeds=np.array(speeds), costs=np.array(costs),
        targets=np.array(chosen), success_iteration=success, min_distance=float(min_distance),
        final_costs=final_costs, final_assignment=final_assignment,
        shape_error=shape_error(pos, formation.positions), collisions=collisions, modes=modes,
        definition_iteration=first_definition, shape_error_at_definition=shape_at_definition, stalled=stalled)


def _true_costs(pos, targets: Targets, params, sensing: Sensing) -> np.ndarray:
    """D of every agent's true view to every target; no pair may be within r_d."""
    views = np.stack([view(sensing.neighbours(pos, i), params) for i in range(len(pos))])
    return cost_matrix(views, targets.views, params)


def _min_pair_distance(pos: np.ndarray) -> float:
    diff = pos[:, None, :] - pos[None, :, :]
    dist = np.hypot(diff[..., 0], diff[..., 1])
    np.fill_diagonal(dist, np.inf)
    return float(dist.min())
