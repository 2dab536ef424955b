"""The other cars: segments that fit a car's outline, and each car's centre from that fit.

The lidar sees one side of a car, or two sides meeting at a corner (an L).
For every candidate segment at once (the arrays hold all their returns), the
rectangle orientation that fits best is searched over 0..90° in steps of
`ORIENTATION_STEP`: the cost is the sum of squared distances of the returns
to the nearest side of their bounding box in that orientation (the L-shape
fit of Zhang et al., 2017). In that frame, the sides facing the lidar are
placed at the mean of their returns; the centre lies half the car's length
or width behind each, or, along an axis where no side faces the lidar, in
the middle of what is seen.

Which side is the long one: both are tried, and a hypothesis must
- not be shorter than what is seen, along either axis;
- cover the angles of its returns and, at an end where the scan sees past
  it (the next return is far behind, or missing), end before that return:
  so a chair leg, a person's leg or a thin post, seen whole, is too narrow
  for any car, and a face longer than a car's is too long;
- leave the returns within the noise of its sides: a round object is no car.
A segment no hypothesis fits is clutter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from carbot.angles import wrap
from carbot.perception.config import PerceptionConfig
from carbot.perception.segment import Segments

ORIENTATION_STEP = np.radians(2.0)
_THETA = np.arange(0.0, np.pi / 2, ORIENTATION_STEP)
_CORNERS = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=float) / 2


@dataclass(frozen=True, eq=False)
class CarFit:
    centre: np.ndarray  # body frame (m)
    yaw: float          # body-frame direction of its long axis (rad, modulo pi)
    points: int         # returns it was fitted to


def find_cars(segs: Segments, candidates: np.ndarray, config: PerceptionConfig) -> list[CarFit]:
    """The segments among `candidates` (segment indices) that are cars, and their fits."""
    if len(candidates) == 0:
        return []
    starts, ends = segs.starts[candidates], segs.ends[candidates]
    sizes = ends - starts
    index = np.concatenate([np.arange(a, b) for a, b in zip(starts, ends)])
    first = np.concatenate([[0], np.cumsum(sizes)[:-1]])  # each segment's first row in `index`
    owner = np.repeat(np.arange(len(candidates)), sizes)
    xy = segs.xy[index]
    sigma = config.noise(segs.distance[starts + sizes // 2])  # per segment

    # The best orientation per segment: returns x orientations, reduced per segment.
    c1 = xy[:, :1] * np.cos(_THETA) + xy[:, 1:] * np.sin(_THETA)
    c2 = -xy[:, :1] * np.sin(_THETA) + xy[:, 1:] * np.cos(_THETA)
    lo1, hi1 = np.minimum.reduceat(c1, first), np.maximum.reduceat(c1, first)
    lo2, hi2 = np.minimum.reduceat(c2, first), np.maximum.reduceat(c2, first)
    d = np.minimum(np.minimum(c1 - lo1[owner], hi1[owner] - c1), np.minimum(c2 - lo2[owner], hi2[owner] - c2))
    best = np.argmin(np.add.reduceat(d * d, first), axis=1)
    theta = _THETA[best]
    rows = np.arange(len(candidates))
    u = np.column_stack([c1[np.arange(len(xy)), best[owner]], c2[np.arange(len(xy)), best[owner]]])
    lo = np.column_stack([lo1[rows, best], lo2[rows, best]])
    hi = np.column_stack([hi1[rows, best], hi2[rows, best]])

    # Sides facing the lidar (at coordinate 0 in this frame): -1 the low side, +1 the high side, 0 none.
    facing = np.where(lo > 0, -1, np.where(hi < 0, 1, 0))
    near = np.where(facing < 0, lo, hi)
    gap = np.abs(u - near[owner])
    gap = np.where(facing[owner] != 0, gap, np.inf)
    on_side = np.argmin(gap, axis=1)  # the facing side each return is nearest to
    residual = gap[np.arange(len(xy)), on_side]
    fitted = residual < 3 * sigma[owner] + 0.01
    side = np.zeros_like(near)
    for axis in range(2):  # each facing side at the mean of its returns (the bounding box is biased by noise)
        take = fitted & (on_side == axis)
        count = np.bincount(owner[take], minlength=len(rows))
        total = np.bincount(owner[take], weights=u[take, axis], minlength=len(rows))
        side[:, axis] = np.where(count > 0, total / np.maximum(count, 1), near[:, axis])
    rms = np.sqrt(np.bincount(owner, weights=np.minimum(residual, 1.0) ** 2) / sizes)

    # Two hypotheses: the long side along axis 1 (h = 0) or along axis 2 (h = 1).
    dims = np.array([[config.car_length, config.car_width], [config.car_width, config.car_length]])
    extent = hi - lo
    tolerance = 3 * sigma + 0.03
    fits = []
    for h in range(2):
        size = np.broadcast_to(dims[h], lo.shape)
        middle = (lo + hi) / 2
        centre_uv = np.where(facing != 0, side - facing * size / 2, middle)
        holds_returns = np.all(extent <= size + tolerance[:, None], axis=1)
        fits.append((centre_uv, holds_returns & _silhouette_fits(segs, candidates, centre_uv, theta, size)))

    cars = []
    for row in range(len(candidates)):
        ok = [h for h in range(2) if fits[h][1][row]]
        if not ok or rms[row] > 2.5 * sigma[row] + 0.01:
            continue
        # Both fit (a side seen whole is as long as either): the longer side seen is the long one.
        h = ok[0] if len(ok) == 1 else int(extent[row, 1] > extent[row, 0])
        cu, cv = fits[h][0][row]
        c, s = np.cos(theta[row]), np.sin(theta[row])
        cars.append(CarFit(np.array([c * cu - s * cv, s * cu + c * cv]),
                           float(wrap(theta[row] + h * np.pi / 2)), int(sizes[row])))
    return _merge_duplicates(cars, config)


def _silhouette_fits(segs: Segments, candidates: np.ndarray, centre_uv: np.ndarray, theta: np.ndarray,
                     size: np.ndarray) -> np.ndarray:
    """Whether each hypothesised rectangle spans its returns' angles and stops before free ends."""
    c, s = np.cos(theta)[:, None], np.sin(theta)[:, None]
    corner_u = centre_uv[:, :1] + _CORNERS[:, 0] * size[:, :1]
    corner_v = centre_uv[:, 1:] + _CORNERS[:, 1] * size[:, 1:]
    x, y = c * corner_u - s * corner_v, s * corner_u + c * corner_v
    starts, last = segs.starts[candidates], segs.ends[candidates] - 1
    mid = (segs.angle[starts] + segs.angle[last]) / 2
    relative = wrap(np.arctan2(y, x) - mid[:, None])
    low, high = relative.min(axis=1), relative.max(axis=1)
    slack = 0.3 * segs.step
    first, final = segs.angle[starts] - mid, segs.angle[last] - mid
    covers = (low <= first + slack) & (high >= final - slack)
    # An end is free when the scan sees well past it there: the next return is farther than a car is deep.
    depth = np.hypot(size[:, 0], size[:, 1])
    free_before = segs.before[candidates] > segs.distance[starts] + depth
    free_after = segs.after[candidates] > segs.distance[last] + depth
    n = len(segs.angle)
    before_angle = np.where(starts > 0, segs.angle[starts - 1], segs.angle[-1] - 2 * np.pi) - mid
    after_angle = np.where(last + 1 < n, segs.angle[(last + 1) % n], segs.angle[0] + 2 * np.pi) - mid
    inside = (~free_before | (low >= before_angle - slack)) & (~free_after | (high <= after_angle + slack))
    return covers & inside


def _merge_duplicates(cars: list[CarFit], config: PerceptionConfig) -> list[CarFit]:
    """One car split in two segments (a gap in its returns) is one car: keep the fit with more returns."""
    kept: list[CarFit] = []
    for car in sorted(cars, key=lambda c: -c.points):
        if all(np.hypot(*(car.centre - other.centre)) > config.car_width for other in kept):
            kept.append(car)
    return kept
