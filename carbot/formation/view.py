"""The view psi of an agent (paper eqs. 3 and 6) and the cost D between views (eq. 4).

psi(theta) = sum_j alpha_j exp(-kappa(r_j) wrap(theta - theta_j)^2), sampled at
theta_b = b 2 pi / B. Views only exist while every neighbour is farther than
r_d: callers check feasibility first, so no inf or NaN ever enters the sums.
"""

from __future__ import annotations

import functools

import numpy as np

from carbot.angles import TWO_PI
from carbot.formation.params import Params

# Work on at most this many (configuration, neighbour, bin) samples at once:
# large enough to amortise numpy's call overhead, small enough to stay in cache.
_CHUNK_SAMPLES = 1 << 17
_TINY = np.finfo(float).tiny


class CollisionError(ValueError):
    """A neighbour is at or inside the danger distance r_d, where the view is infinite."""


def kappa(r, params: Params):
    """Peak sharpness for neighbours at distance r (docs/design.md §2: `paper` or `convolved`)."""
    r2 = np.square(r)
    if params.kernel == "paper":
        return params.beta * r2 + params.tau
    return params.beta * r2 / (1.0 + params.tau * params.beta * r2)


def collision_weights(r, params: Params):
    """alpha_j of eq. (6); r must be greater than r_d everywhere."""
    r = np.asarray(r, dtype=float)
    _check_feasible(r, params)
    far = r > params.r_s
    if np.count_nonzero(far) == far.size:  # the usual case: every neighbour beyond r_s
        return np.full(r.shape, params.alpha)
    return _weights_with_near(r, far, params)


def _log_weights(r: np.ndarray, params: Params):
    """log alpha_j for the distances r (any shape); a float when every neighbour is beyond r_s."""
    _check_feasible(r, params)
    far = r > params.r_s
    if np.count_nonzero(far) == far.size:
        return _log_alpha(params.alpha)
    return np.log(_weights_with_near(r, far, params))


def _check_feasible(r: np.ndarray, params: Params) -> None:
    feasible = (r > params.r_d) & (r < np.inf)  # one test for the usual case (NaN fails it too)
    if np.count_nonzero(feasible) < feasible.size:  # cheaper than .all() on a planning step's few distances
        if not np.isfinite(r).all():
            raise ValueError("neighbour distances must be finite numbers")
        raise CollisionError(f"a neighbour is within r_d = {params.r_d} m (closest at {r.min():.3f} m)")


def _weights_with_near(r: np.ndarray, far: np.ndarray, params: Params) -> np.ndarray:
    # r_d < r means the denominator is positive; np.maximum keeps it so under rounding.
    near = r / np.maximum(r - params.r_d, _TINY)
    return np.where(far, params.alpha, near)


@functools.lru_cache(maxsize=8)
def _log_alpha(alpha: float) -> float:
    """log alpha by numpy's log, as `_log_weights` takes it of an array of weights: the same bits."""
    return float(np.log(np.array([alpha]))[0])


def bin_angles(params: Params) -> np.ndarray:
    """theta_b for b = 0 .. B-1 (read-only, shared)."""
    return _bin_angles(params.bins)


@functools.lru_cache(maxsize=8)
def _bin_angles(bins: int) -> np.ndarray:
    angles = np.arange(bins) * (2.0 * np.pi / bins)
    angles.setflags(write=False)
    return angles


def view(relative_positions, params: Params) -> np.ndarray:
    """psi on B bins for neighbours at `relative_positions` (M x 2, global frame, metres)."""
    rel = np.asarray(relative_positions, dtype=float).reshape(-1, 2)
    return views_of(rel[None], params)[0]


def cost(psi, target, params: Params) -> float:
    """D(psi, psi*) = sum_b (psi[b] - psi*[b])^2 2 pi / B."""
    diff = np.asarray(psi) - np.asarray(target)
    return float(np.dot(diff, diff) * params.bin_width)


def costs_of_configurations(relative_positions, target, params: Params) -> np.ndarray:
    """D to `target` for each of C neighbour configurations (C x M x 2); all must be feasible."""
    rel = np.asarray(relative_positions, dtype=float)
    count, neighbours = rel.shape[:2]
    per_chunk = max(1, _CHUNK_SAMPLES // max(1, neighbours * params.bins))
    if count <= per_chunk:  # one chunk (a planning step's handful): as the loop below, with fewer calls
        psi = views_of(rel, params)
        psi -= target
        return np.einsum("cb,cb->c", psi, psi) * params.bin_width
    out = np.empty(count)
    for start in range(0, count, per_chunk):
        psi = views_of(rel[start:start + per_chunk], params)
        psi -= target
        out[start:start + per_chunk] = np.einsum("cb,cb->c", psi, psi) * params.bin_width
    return out


def views_of(rel: np.ndarray, params: Params) -> np.ndarray:
    """Views of C configurations of M neighbours each (C x M x 2 -> C x B)."""
    count, neighbours = rel.shape[:2]
    if neighbours == 0:
        return np.zeros((count, params.bins))
    x, y = rel[..., 0], rel[..., 1]
    r = np.hypot(x, y)
    log_weight = _log_weights(r, params)
    sharpness = kappa(r, params)
    np.negative(sharpness, out=sharpness)
    bearing = np.arctan2(y, x)
    np.mod(bearing, TWO_PI, out=bearing)
    # |wrap(theta - theta_j)| = min(|d|, 2 pi - |d|) for d in (-2 pi, 2 pi): cheaper than a modulo.
    d = bin_angles(params) - bearing[..., None]
    np.abs(d, out=d)
    np.minimum(d, TWO_PI - d, out=d)
    np.square(d, out=d)
    d *= sharpness[..., None]
    d += log_weight if isinstance(log_weight, float) else log_weight[..., None]  # alpha_j exp(x) = exp(x + log alpha_j)
    np.exp(d, out=d)
    return d.sum(axis=1)


def cost_matrix(views, targets, params: Params) -> np.ndarray:
    """D between every view (rows) and every target (columns), never negative."""
    views = np.atleast_2d(views)
    targets = np.atleast_2d(targets)
    sq = (np.einsum("ib,ib->i", views, views)[:, None] + np.einsum("jb,jb->j", targets, targets)[None, :]
          - 2.0 * views @ targets.T)
    return np.maximum(sq, 0.0) * params.bin_width
