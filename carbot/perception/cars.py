"""The other cars: segments that fit a car's outline, and each car's centre from that fit.

The lidar sees one side of a car, or two sides meeting at a corner (an L).
Its distances are noisy (1 % of the range: 3 cm at 3 m, as much as a car's
side is long divided by ten), its angles are not (0.1°), so the fit uses both:
the outline (a car_length x car_width rectangle) is tried at every yaw in
steps of `YAW_STEP` over 180°, for all candidate segments at once, and
- the sides facing the lidar are placed at the mean of the returns nearest
  to them, the centre half a length or width behind; along an axis with no
  side facing the lidar, in the middle of what is seen;
- the fit costs the returns' distances to the outline, in noise standard
  deviations, plus the outline's overhang in angle: it must span its
  returns, and at an end where the next return's ray passes through where
  the outline would be (that return lies behind it), stop before it.
The yaw of least cost wins; a segment whose best fit still leaves returns off
the outline (a round bin, a curved leg), or overhangs a free end (a chair
leg, a person's leg, a post: too narrow for any car seen whole), or is longer
than a car, is clutter; so is one covering less than `MIN_COVERAGE` of the
fitted car's silhouette (a small piece beside an object that hides the rest
could be anything, and a car at least half visible covers more), and one the
scan sees past at neither end (a piece between two things in front of it).
So is a straight run of returns longer than a car's long side (a box's face:
a car's returns that long turn its corner), and one with an end hidden behind
something nearer that fits the outline less closely than `MAX_RESIDUAL_HIDDEN`
(there the outline's extent is not seen, so only the fit tells).
Within `CLOSE_RANGE`, fewer than `CLOSE_MIN_POINTS` returns are clutter: a car
that near and at least half visible shows more, and three noisy returns fit
a piece of anything.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from carbot.angles import TWO_PI, wrap
from carbot.kinematics.geometry import UNIT_SQUARE
from carbot.perception.config import PerceptionConfig
from carbot.perception.segment import STEP_SIGMAS, Segments

YAW_STEP = math.radians(5.0)
_YAW = np.arange(0.0, np.pi, YAW_STEP)
_COS, _SIN = np.cos(_YAW), np.sin(_YAW)
_YAW_FLOAT, _COS_FLOAT, _SIN_FLOAT = _YAW.tolist(), _COS.tolist(), _SIN.tolist()
FIT_FLOOR = 0.01       # m added to the noise: the yaw grid and a car's rounded corners
OUTLIER = 3.0          # returns farther than this many sigmas from the outline count no more (mixed pixels)
MAX_RESIDUAL = 1.2     # mean squared distance to the outline, in sigmas^2, of a car
MAX_RESIDUAL_HIDDEN = 0.7  # the same, of a car with an end hidden (measured: docs/perception.md)
ANGLE_SIGMA = 0.5      # of a sample step: the precision of a silhouette edge (beam width, jitter)
MAX_OVERHANG = 0.8     # of a sample step: the most a car's outline may reach past a free end's return
MAX_SHORT = 0.5        # of a sample step: the most a car may fall short of its returns (a mixed pixel: half a beam)
CLOSE_RANGE = 4.5      # m: within it a car needs CLOSE_MIN_POINTS returns (measured: no half-visible car lost)
CLOSE_MIN_POINTS = 4
MIN_COVERAGE = 0.45    # the least share of a car's silhouette (in angle) its returns must cover
LONG_FACE_NOISE = 0.75  # sigmas of distance noise allowed along a straight face beyond a car's length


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
    first = sizes.cumsum() - sizes  # each segment's first row among the candidates' returns
    xy = segs.xy[np.arange(sizes.sum()) + (starts - first).repeat(sizes)]
    sigma = segs.sigma[starts + sizes // 2] + FIT_FLOOR  # per segment
    # The returns just outside each segment's ends (row 0: before its first, row 1: after its last).
    beside = np.array([segs.before[candidates], segs.after[candidates]])

    # Every yaw of the grid; a parabola through the best and its two neighbours gives the yaw between,
    # and the centre moves along the same parabola.
    cost, (centre, residual, overhang, coverage) = _fit(segs, starts, ends - 1, beside, xy, first, sizes, sigma,
                                                        _outline(config.car_length, config.car_width))
    rows = np.arange(len(candidates))
    best = cost.argmin(axis=1)
    centres, yaws = _interpolated(cost, centre, best)

    fitted = residual[rows, best]
    long_face = _one_long_face(xy, first, sizes, sigma, fitted, config.car_length)
    far = np.hypot(*centres.T) > CLOSE_RANGE
    ends_seen = _ends(segs.distance[starts].tolist(), segs.distance[ends - 1].tolist(), beside.tolist(), sigma.tolist())
    cars = []
    # A handful of segments: plain numbers, where numpy's per-call cost is all of it.
    for row, (fit, over, covered, (seen_past, hidden), one_face, points, far_off) in enumerate(zip(
            fitted.tolist(), overhang[rows, best].tolist(), coverage[rows, best].tolist(), ends_seen,
            long_face.tolist(), sizes.tolist(), far.tolist())):
        if (fit <= MAX_RESIDUAL and over <= MAX_OVERHANG and covered >= MIN_COVERAGE and seen_past and not one_face
                # With an end hidden, a piece of anything of a car's size fits the outline there (a box's face
                # behind something nearer): only how closely the returns lie on it tells, and it must tell more.
                and (not hidden or fit <= MAX_RESIDUAL_HIDDEN)
                # Nearby, three returns are too few to tell a car from clutter; a car at least half visible
                # shows more.
                and (points >= CLOSE_MIN_POINTS or far_off)):
            cars.append(CarFit(centres[row], yaws[row], points))
    return _merge_duplicates(cars, config)


def _interpolated(cost: np.ndarray, centre: np.ndarray, best: np.ndarray) -> tuple[np.ndarray, list[float]]:
    """Each segment's centre (body frame, segments x 2) and yaw between the grid's yaws: the parabola
    through the cost at its best yaw (`best`) and the two beside it, and the centre moved along it.
    Plain floats: a handful of segments, three yaws each, where numpy's per-call cost is all of it."""
    costs, along, across = cost.tolist(), centre[0].tolist(), centre[1].tolist()
    centres: list[tuple[float, float]] = []
    yaws: list[float] = []
    for row, k in enumerate(best.tolist()):
        around = ((k - 1) % len(_YAW), k, (k + 1) % len(_YAW))
        below, here, above = (costs[row][j] for j in around)
        curvature = below - 2 * here + above
        shift = min(max(0.5 * (below - above) / curvature, -0.5), 0.5) if curvature > 0 else 0.0
        w0, w1, w2 = shift * (shift - 1) / 2, 1 - shift * shift, shift * (shift + 1) / 2
        (x0, y0), (x1, y1), (x2, y2) = ((_COS_FLOAT[j] * along[row][j] - _SIN_FLOAT[j] * across[row][j],
                                         _SIN_FLOAT[j] * along[row][j] + _COS_FLOAT[j] * across[row][j])
                                        for j in around)
        centres.append((w0 * x0 + w1 * x1 + w2 * x2, w0 * y0 + w1 * y1 + w2 * y2))
        yaws.append(wrap(_YAW_FLOAT[k] + shift * YAW_STEP))
    return np.array(centres).reshape(-1, 2), yaws


@functools.lru_cache(maxsize=4)
def _outline(length: float, width: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A car's outline, constant per configuration: half its length and width (2 x 1 x 1), and its
    corners' offsets from its centre along its length and across (4 x 1 x 1 each: `UNIT_SQUARE`'s order)."""
    corners = UNIT_SQUARE * (length, width)
    return np.array([[[length / 2]], [[width / 2]]]), corners[:, :1, None], corners[:, 1:, None]


def _fit(segs, starts, last, beside, xy, first, sizes, sigma, outline):
    """The outline fitted at each yaw (segments x yaws): cost, and (centre in its frame, residual, overhang)."""
    # Returns in each yaw's frame: axis 0 along the car's length, axis 1 across. Shape: 2 x returns x yaws.
    x, y = xy[:, :1], xy[:, 1:]
    coords = np.array([x * _COS + y * _SIN, y * _COS - x * _SIN])
    half = outline[0]
    # Each return with its segment's centre and noise: repeated, several times cheaper than indexed by owner.
    noise = sigma.repeat(sizes)[:, None]
    centre = _centres(coords, first, sizes, half, noise)

    # Cost 1: distance of each return to the outline (signed distance to the rectangle), in sigmas.
    q = np.abs(coords - centre.repeat(sizes, axis=1)) - half
    beyond = np.maximum(q, 0.0)
    outside = np.sqrt(beyond[0] ** 2 + beyond[1] ** 2)  # np.hypot is several times slower
    distance = (outside + np.minimum(np.maximum(q[0], q[1]), 0.0)) / noise
    residual = np.add.reduceat(np.minimum(distance ** 2, OUTLIER ** 2), first) / sizes[:, None]
    # A return off the outline inside the segment (not a mixed pixel at its ends): longer than a car.
    inner = np.ones(len(xy), dtype=bool)
    inner[first] = inner[first + sizes - 1] = False
    worst = np.maximum.reduceat(np.where(inner[:, None], np.abs(distance), 0.0), first)
    residual = np.where(worst > OUTLIER, residual + OUTLIER ** 2, residual)

    # Cost 2: the outline's overhang in angle beyond what the scan allows.
    overhang, coverage = _overhang(segs, starts, last, beside, centre, outline, sigma)
    return residual + (overhang / ANGLE_SIGMA) ** 2, (centre, residual, overhang, coverage)


def _centres(coords: np.ndarray, first: np.ndarray, sizes: np.ndarray, half: np.ndarray, noise: np.ndarray):
    """The outline's centre coordinates along both axes for every segment and yaw (2 x segments x yaws).

    On each axis the side facing the lidar (at coordinate 0) is the low side
    if all returns lie above 0, the high side if all lie below; it sits at
    the mean of the returns nearer to it than to the other axis' facing side.
    """
    lo, hi = np.minimum.reduceat(coords, first, axis=1), np.maximum.reduceat(coords, first, axis=1)
    low_facing = lo > 0  # all returns above 0: the low side faces the lidar
    facing = np.where(low_facing, -1, np.where(hi < 0, 1, 0))
    has_face = facing != 0
    near = np.where(low_facing, lo, hi)
    gap = np.where(has_face.repeat(sizes, axis=1), np.abs(coords - near.repeat(sizes, axis=1)), np.inf)
    mine = (gap <= gap[::-1]) & (gap < OUTLIER * noise)
    count = np.add.reduceat(mine, first, axis=1, dtype=float)
    side = np.add.reduceat(np.where(mine, coords, 0.0), first, axis=1) / np.maximum(count, 1.0)
    side = np.where(count > 0, side, near)
    return np.where(has_face, side - facing * half, (lo + hi) / 2)


def _overhang(segs: Segments, starts: np.ndarray, last: np.ndarray, beside: np.ndarray, centre, outline,
              sigma: np.ndarray):
    """How far (in sample steps, scaled to MAX_OVERHANG) each outline's silhouette falls short of its
    returns or reaches past a free end, and the share of the silhouette's angle its returns cover."""
    n, step = len(segs.angle), segs.step
    # Free end: the scan sees past it there, through where the outline would be; or a run of samples
    # without returns (nothing within range) follows, from the next sample's angle on. Row 0: before the
    # first return, row 1: after the last (its angle unwrapped past the scan's ends).
    outside = np.array([starts - 1, last + 1]) % n
    # Bearings relative to each segment's middle, so that no wrapping is needed: its first and last
    # return's, and the returns' outside it (after a gap, the next sample's). Plain floats: a handful of segments.
    first_angle, last_angle, before_angle, after_angle = (
        segs.angle[np.concatenate([starts, last, *outside])].reshape(4, -1).tolist())
    mids, ends, beyond, coverage = [], [], [], []
    for k, (start, end, (before, after)) in enumerate(zip(starts.tolist(), last.tolist(), beside.T.tolist())):
        mid = (first_angle[k] + last_angle[k]) / 2
        first, final = first_angle[k] - mid, last_angle[k] - mid
        before_turned = before_angle[k] - TWO_PI if start == 0 else before_angle[k]
        after_turned = after_angle[k] + TWO_PI if end + 1 == n else after_angle[k]
        mids.append(mid)
        ends.append((first, final))
        beyond.append((first - step if math.isinf(before) else before_turned - mid,
                       final + step if math.isinf(after) else after_turned - mid))
        coverage.append(final - first + step)
    first, final = np.array(ends).T[:, :, None]
    angle = np.array(beyond).T[:, :, None]
    # Corner bearings: the outline's frame turned by yaw - mid.
    # Corners first (4 x segments x yaws): numpy is several times slower on a last axis of four.
    turn = _YAW - np.array(mids)[:, None]
    c, s = np.cos(turn), np.sin(turn)
    u, v = centre[0] + outline[1], centre[1] + outline[2]
    relative = np.arctan2(s * u + c * v, c * u - s * v)
    # The four corners' extremes pairwise: a reduction over an axis of four costs several times more.
    low = np.minimum(np.minimum(relative[0], relative[1]), np.minimum(relative[2], relative[3]))
    high = np.maximum(np.maximum(relative[0], relative[1]), np.maximum(relative[2], relative[3]))

    # The outline's sides on each axis, low and high: its corners' coordinates (UNIT_SQUARE's order).
    free = np.isinf(beside)[:, :, None] | _free(segs, outside, ((u[1], u[0]), (v[2], v[0])), sigma)
    # The silhouette must hold its own returns' angles (they are precise), and may reach a little past a
    # free end's return (a beam is 0.6° wide and may see the edge's mixed depth), no more.
    short = np.maximum(low - first, final - high)
    past = np.maximum(np.where(free[0], angle[0] - low, -np.inf), np.where(free[1], high - angle[1], -np.inf))
    over = np.maximum(np.maximum(short, 0.0) * (MAX_OVERHANG / MAX_SHORT), np.maximum(past, 0.0))
    return over / step, np.array(coverage)[:, None] / np.maximum(high - low, step)


def _free(segs: Segments, outside: np.ndarray, sides, sigma: np.ndarray) -> np.ndarray:
    """Whether the returns `outside` each segment (ends x segments) passed through the outline
    (ends x segments x yaws) whose `sides` (per axis of its frame: the low and the high side's
    coordinate, segments x yaws) are given.

    It did if its ray crosses the outline and it lies clearly behind the
    crossing; on the outline it is the car's own side (cut off at a slant),
    in front of it an object hiding the car.
    """
    c, s = _COS, _SIN
    distance = segs.distance[outside][..., None]
    direction = segs.xy[outside] / distance
    dx, dy = direction[..., :1], direction[..., 1:]
    # The ray from the lidar in each outline's own frame (slab test against the rectangle).
    near, far = 0.0, np.inf
    with np.errstate(divide="ignore", invalid="ignore"):
        for (low, high), d in zip(sides, (dx * c + dy * s, -dx * s + dy * c)):
            t1, t2 = low / d, high / d
            near = np.maximum(near, np.fmin(t1, t2))
            far = np.minimum(far, np.fmax(t1, t2))
    crosses = (near <= far) & (far > 0)
    return crosses & (distance > near + OUTLIER * sigma[:, None])


def _one_long_face(xy, first, sizes, sigma, residual, length: float) -> np.ndarray:
    """Whether each segment is one straight face longer than a car's longest side.

    A car's returns longer than its long side must turn its corner: an L. When
    a straight line explains them as well as the fitted outline does, they are
    one face (a box's, seen whole or with an end hidden), and no car has a face
    that long; the distance noise, part of which falls along the line, is
    allowed for. A fit of an L to a straight face is how a box's face seen
    whole passed for a car (measured: docs/perception.md).
    """
    # The line through each segment's returns (total least squares: the 2 x 2 scatter's eigenvectors).
    mean = np.add.reduceat(xy, first) / sizes[:, None]
    d = xy - mean.repeat(sizes, axis=0)
    sxx, syy = np.add.reduceat(d * d, first).T
    sxy = np.add.reduceat(d[:, 0] * d[:, 1], first)
    across = (sxx + syy) / 2 - np.sqrt(((sxx - syy) / 2) ** 2 + sxy ** 2)  # the smaller eigenvalue
    line_residual = across / (sigma ** 2 * sizes)
    direction = (np.arctan2(2 * sxy, sxx - syy) / 2).repeat(sizes)
    along = d[:, 0] * np.cos(direction) + d[:, 1] * np.sin(direction)
    extent = np.maximum.reduceat(along, first) - np.minimum.reduceat(along, first)
    return (extent > length + LONG_FACE_NOISE * sigma) & (line_residual <= residual)


def _ends(first: list[float], final: list[float], beside: list[list[float]],
          sigma: list[float]) -> list[tuple[bool, bool]]:
    """Per segment (its first and last return's distances, the distances of the returns before and
    after it, its noise), whether the scan sees past at least one of its ends, and whether one of its
    ends is hidden (the return beside it is nearer: something in front).

    A car at least half visible shows one of its silhouette's edges; a piece of
    something between two objects in front of it shows none. Behind a hiding
    object the outline's extent is not seen, so it is no evidence of a car.
    """
    ends = []
    for here, there, before, after, noise in zip(first, final, *beside, sigma):  # a handful: plain numbers
        margin = STEP_SIGMAS * noise
        seen_past = before > here + margin or after > there + margin
        ends.append((seen_past, before < here - margin or after < there - margin))
    return ends


def _merge_duplicates(cars: list[CarFit], config: PerceptionConfig) -> list[CarFit]:
    """One car split in two segments (a gap in its returns) is one car: keep the fit with more returns."""
    kept: list[CarFit] = []
    places: list[tuple[float, float]] = []  # the kept cars' centres as plain floats: a handful of cars
    for car in sorted(cars, key=lambda c: -c.points):
        x, y = car.centre.tolist()
        if all(math.hypot(x - u, y - v) > config.car_width for u, v in places):
            kept.append(car)
            places.append((x, y))
    return kept
