"""Which place of the formation an agent takes (paper eq. 5 and docs/design.md §2 `joint`)."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from carbot.formation.params import Params
from carbot.formation.shape import Targets
from carbot.formation.view import CollisionError, cost_matrix, view, views_of

_ORIGIN = np.zeros((1, 2))  # this agent: where its relative positions start from
_ORIGIN.setflags(write=False)


@dataclass(frozen=True)
class Assignment:
    target: int            # index of the chosen place (an index into the targets, not an agent id)
    costs: np.ndarray      # D from this agent's view to every target
    method: str            # what decided it: "greedy" or "joint"


def assign(relative_positions, targets: Targets, params: Params) -> Assignment:
    """The place this agent takes, given the neighbours it sees and the formation's targets.

    `joint` needs the agent to see every other agent (one fewer than there are
    places), none of them within r_d of another; otherwise it falls back to the
    paper's greedy choice. The agent's own neighbours must be beyond r_d.
    """
    rel = np.asarray(relative_positions, dtype=float).reshape(-1, 2)
    if params.assignment == "joint" and len(rel) + 1 == len(targets):
        try:
            return _joint(rel, targets, params)
        except CollisionError:
            pass  # two neighbours within r_d of each other: their views do not exist
    own_costs = cost_matrix(view(rel, params), targets.views, params)[0]
    return Assignment(int(np.argmin(own_costs)), own_costs, "greedy")


def _joint(rel: np.ndarray, targets: Targets, params: Params) -> Assignment:
    """Solve the whole assignment from this agent's measurements and take its own place.

    Every agent that sees all others sees the same point set up to translation, so
    they all solve the same problem; ordering the points by their position about
    the centroid (not by how they were sensed) makes ties break alike everywhere.
    """
    points = np.concatenate([_ORIGIN, rel])
    centred = points - points.sum(axis=0) / len(points)  # the mean, as np.mean takes it, at less cost
    order = np.lexsort((centred[:, 1], centred[:, 0]))
    points = points[order]
    self_row = int(order.argmin())  # where point 0, this agent, went
    count = len(points)
    if targets.sensing_radius is None:
        # All views in one batch: row k holds the others as seen from point k (row
        # self_row is this agent's own view).
        views = views_of(points[_others(count)] - points[:, None, :], params)
        costs = cost_matrix(views, targets.views, params)
        own_costs = costs[self_row]
    else:  # each point sees a different number of the others; the agent itself sees them all
        views = np.stack([view(_within(np.delete(points, k, axis=0) - points[k], targets.sensing_radius), params)
                          for k in range(count)])
        costs = cost_matrix(views, targets.views, params)
        own_costs = cost_matrix(view(rel, params), targets.views, params)[0]
    rows, cols = linear_sum_assignment(costs)
    return Assignment(int(cols[rows == self_row][0]), own_costs, "joint")


@functools.lru_cache(maxsize=16)
def _others(count: int) -> np.ndarray:
    """Row k: the indices 0..count-1 without k."""
    return np.array([[m for m in range(count) if m != k] for k in range(count)])


def _within(rel: np.ndarray, radius: float) -> np.ndarray:
    return rel[np.hypot(rel[:, 0], rel[:, 1]) <= radius]
