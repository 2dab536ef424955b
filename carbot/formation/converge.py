"""Has the swarm reached the formation? Definition 2.3 and the shape error."""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment


def converged(costs, delta: float) -> bool:
    """Definition 2.3: some permutation sigma gives D_i(psi*_sigma(i)) < delta for every agent i.

    `costs[i, j]` is D from agent i's view to target j (agents x targets, as many
    agents as targets).
    """
    costs = np.asarray(costs, dtype=float)
    if costs.ndim != 2 or costs.shape[0] != costs.shape[1]:
        raise ValueError(f"need a square agents x targets cost matrix, got shape {costs.shape}")
    misses = (costs >= delta).astype(float)
    rows, cols = linear_sum_assignment(misses)
    return bool(misses[rows, cols].sum() == 0)


def shape_error(positions, formation_positions) -> float:
    """RMS distance from the agents to the formation after the best translation and assignment.

    With as many agents as places, the best translation maps centroid onto
    centroid whatever the assignment, so the two problems separate exactly.
    """
    p = np.asarray(positions, dtype=float)
    f = np.asarray(formation_positions, dtype=float)
    if p.shape != f.shape:
        raise ValueError(f"{len(p)} agents for {len(f)} places")
    p = p - p.mean(axis=0)
    f = f - f.mean(axis=0)
    sq = ((p[:, None, :] - f[None, :, :]) ** 2).sum(axis=2)
    rows, cols = linear_sum_assignment(sq)
    return float(np.sqrt(sq[rows, cols].mean()))


def placed(own, others, places) -> np.ndarray:
    """The formation where this agent's measurements put it, its own place first ((K + 1) x 2).

    `own`: the agent's position; `others`: the other agents' (M x 2, same
    frame); `places`: the other places relative to the agent's chosen one
    (Targets.places[j]). The formation is set on the agent, the others are
    matched to the nearest places (an assignment), and the whole shifted by
    the mean residual of the matched pairs, the agent's own (zero) included:
    the least-squares translation for that assignment. So an agent in its
    place among agents in theirs sees its place where it stands.
    """
    own = np.asarray(own, dtype=float).reshape(2)
    anchored = np.vstack([np.zeros((1, 2)), np.asarray(places, dtype=float).reshape(-1, 2)]) + own
    others = np.asarray(others, dtype=float).reshape(-1, 2)
    if not len(others) or len(anchored) == 1:
        return anchored
    sq = ((others[:, None, :] - anchored[None, 1:, :]) ** 2).sum(axis=2)
    rows, cols = linear_sum_assignment(sq)
    shift = (others[rows] - anchored[1 + cols]).sum(axis=0) / (len(rows) + 1)
    return anchored + shift
