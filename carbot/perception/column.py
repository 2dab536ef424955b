"""The reference column, and from it which wall is north.

The column stands `column_from_north` from the north wall and
`column_from_east` from the east wall, east being north turned clockwise by
90°. Each of the room frame's four directions is tried as north: the walls
found then say where the column would be, and the returns inside that square
(the column is a compact object standing in front of the corner, 0.35 m
clear of both walls by default) say whether it is there. Exactly one corner
holds it; none seen is `no_column`, two is `walls_ambiguous`. The returns
must lie on the faces the column turns to the lidar and span a good part of
its silhouette: a car or a box standing about where the column would be in
another corner does not pass for it.

The column's centre is then fitted to the faces the lidar sees: a face's
position is the median of its returns, the centre half a side behind it; a
face with no returns keeps the position the walls predict.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from carbot.angles import TWO_PI
from carbot.perception.cars import ANGLE_SIGMA
from carbot.perception.config import PerceptionConfig
from carbot.perception.segment import STEP_SIGMAS, Segments
from carbot.perception.walls import Room

_AXES = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])  # room frame directions k = 0..3
_AXES_FLOAT = _AXES.tolist()
MAX_TOLERANCE = 0.12  # m: the square searched is never grown by more, so walls behind stay out
PAST_MARGIN = 0.05  # m beyond the column's far side: a return there saw past where the walls put it
MIN_COVERAGE = 0.4    # the least share of the column's silhouette (in angle) its returns must span
MAX_OFFSET_SIGMAS = 4.0  # the column's faces may lie this many sigma (plus 2 cm) off where the walls put them
HINT_TOLERANCE = 0.1   # rad: the most a known heading may be off the nearest of the walls' four (odometry)
# An exact fit: each face's median within EXACT_SIGMAS of its noise (sigma / sqrt(returns)) plus
# WALLS_BIAS (the walls' own placement) of where the walls put it, that bound itself within
# EXACT_LIMIT: a look-alike's faces lie further off (a box 4 cm bigger or smaller: 2 cm; a bin: more).
EXACT_SIGMAS = 2.5
WALLS_BIAS = 0.008
EXACT_LIMIT = 0.015
EXACT_SPREAD = 3.0  # the most the returns of an exact fit may scatter about its faces: mean square, in sigma^2


@dataclass(frozen=True, eq=False)
class Column:
    north: int                 # the room frame direction (0..3) that is north
    centre: np.ndarray | None  # room frame (m); None when neither seen nor placed by the north and east walls
    members: np.ndarray        # indices of its returns
    seen: bool = True          # False: north from a known heading (`column_from_heading`), the column not seen
    exact: bool = False        # both faces seen where the walls put them, precisely enough to tell a look-alike
    offset: np.ndarray | None = None  # room frame (m): the fit less where the walls put it
    weight: np.ndarray | None = None  # 1/variance (m^-2) of each axis' face position


def find_column(segs: Segments, room: Room, config: PerceptionConfig, hint: float | None = None) -> Column | str:
    """The column, or the status saying why it cannot be told: 'no_column' or 'walls_ambiguous'.
    `hint`: the heading tracked so far (rad), which picks among corners that could each be it."""
    return choose(column_candidates(segs, room, config), segs, room, config, hint)


def column_candidates(segs: Segments, room: Room, config: PerceptionConfig) -> list[Column]:
    """Every corner holding something that looks like the column, where the walls put it."""
    uv = room.to_room(segs.xy)
    half = config.column_size / 2
    # Every corner the walls place the column in, its square searched for all of them at once.
    norths, centres, sigmas = [], [], []
    for north in range(4):
        centre = _predicted(room, north, config)
        if centre is not None:
            norths.append(north)
            centres.append(centre)
            sigmas.append(config.noise_at(math.hypot(*centre)))
    if not norths:
        return []
    reach = np.array([half + (min(2 * sigma, MAX_TOLERANCE) + 0.02) for sigma in sigmas])[:, None]
    # Corners x returns, each axis on its own (numpy is several times slower on an n x 2 array's rows).
    place = np.array(centres)
    u, v = uv.T
    within = (np.abs(u - place[:, :1]) <= reach) & (np.abs(v - place[:, 1:]) <= reach)
    found = []
    for j in (within.sum(axis=1) >= config.column_min_points).nonzero()[0]:
        north, centre, sigma = norths[j], place[j], sigmas[j]
        inside = within[j].nonzero()[0]
        fitted, weight, spread = _fit(uv[inside], segs.sigma[inside], centre, half)
        # The column stands exactly where the walls put it: its faces within the noise of there (a pair
        # of posts or a box near a corner sits elsewhere in the square searched).
        off = fitted - centre
        if np.abs(off).max() > MAX_OFFSET_SIGMAS * sigma + 0.02:
            continue
        if _looks_like_the_column(segs, uv, inside, fitted, half, sigma, config):
            # Exact only if its returns lie on the two flat faces as closely as their noise allows: a bin's
            # round side spreads them by centimetres about the faces' medians (mean square 6-12 sigma^2
            # within 1.6 m; the column's below 1), while its medians can lie where the column's faces do.
            found.append(Column(north, fitted, inside, offset=off, weight=weight,
                                exact=spread <= EXACT_SPREAD and is_exact(off, weight)))
    return found


def is_exact(offset: np.ndarray, weight: np.ndarray, limit: float = EXACT_LIMIT) -> bool:
    """Whether a fit `offset` (m, per axis) from where the walls put the column, measured with `weight`
    (1/variance per axis), is exact: both faces measured, within the bound, the bound within `limit`."""
    weights = weight.tolist()  # two numbers: plain floats
    if any(w <= 0 for w in weights):
        return False
    bounds = [EXACT_SIGMAS / math.sqrt(w) + WALLS_BIAS for w in weights]
    return all(abs(o) <= b for o, b in zip(offset.tolist(), bounds)) and all(b <= limit for b in bounds)


def choose(found: list[Column], segs: Segments, room: Room, config: PerceptionConfig,
           hint: float | None = None) -> Column | str:
    """North from the corners that hold a column: exactly one, and no other corner could hold it
    unseen, or its fit exact; with a `hint` (the heading tracked so far), the one it points to."""
    if not found:
        return "no_column"
    if hint is not None:
        north = hint_north(room, hint)
        picked = [c for c in found if c.north == north]
        if picked:
            return picked[0]
    if len(found) > 1:
        return "walls_ambiguous"
    # One corner holds a column: it is the column only if the column can be in no other corner. The
    # real one hidden (a car in front of it) and a look-alike in another corner (a bin, a box about
    # its size about where it would stand) give the same scan: the look-alike alone in view.
    # Only a corner whose place the scan sees empty cannot hold it; unless the fit is exact.
    if not found[0].exact and any(north != found[0].north and _could_hold(segs, room, north, config)
                                  for north in range(4)):
        return "walls_ambiguous"
    return found[0]


def hint_north(room: Room, heading: float) -> int | None:
    """The room direction that is north if the car's heading is `heading` (None: that heading lies
    more than HINT_TOLERANCE off all four the walls allow)."""
    quarters = (np.pi / 2 - heading - room.orientation) / (np.pi / 2)
    north = round(quarters)
    if abs(quarters - north) * np.pi / 2 > HINT_TOLERANCE:
        return None
    return north % 4


def _could_hold(segs: Segments, room: Room, north: int, config: PerceptionConfig) -> bool:
    """Whether the column could stand, unseen, where the walls put it if room direction `north` were
    north: the walls do not say where that is (a wall not seen), or no return shows its place empty."""
    centre = _predicted(room, north, config)
    return centre is None or not _seen_inside(segs, room, centre, config)


def open_corners(segs: Segments, room: Room, config: PerceptionConfig) -> list[bool]:
    """For each room direction taken as north (0..3): whether the column could stand there unseen."""
    return [_could_hold(segs, room, north, config) for north in range(4)]


def _seen_inside(segs: Segments, room: Room, centre: tuple[float, float], config: PerceptionConfig) -> bool:
    """Whether the returns show the column's square at `centre` (room frame) empty: rays well inside
    its silhouette that end behind its near faces, where the column would have stopped them, by
    more than the noise (one ray by far, or all of them on average: a bin or a box of another size
    or at another distance than the column, standing about where it would). Returns in front of its
    faces (something before it) say nothing."""
    half = config.column_size / 2
    direction = segs.angle - room.orientation
    du, dv = np.cos(direction), np.sin(direction)
    cu, cv = centre
    with np.errstate(divide="ignore", invalid="ignore"):
        # Slabs: where each ray enters and leaves the square, and the same for the square shrunk by
        # an edge's precision (a beam across its edge may return anything in between).
        t_in, t_out = _slabs(du, dv, cu, cv, half)
        margin = ANGLE_SIGMA * segs.step * max(math.hypot(cu, cv), 0.5)
        s_in, s_out = _slabs(du, dv, cu, cv, max(half - margin, 0.02))
    through = np.isfinite(s_in) & (s_in <= s_out) & (s_out > 0)
    if not through.any():
        return False
    excess = segs.distance[through] - t_in[through]
    sigma = segs.sigma[through]
    behind = excess > -3 * sigma - 0.05  # the rest stopped in front of it: something else is nearer
    if not behind.any():
        return False
    excess, sigma = excess[behind], sigma[behind]
    if (excess > 4 * sigma + 0.03).any():
        return True
    return bool(len(excess) >= 2 and excess.mean() > 3 * sigma.mean() / math.sqrt(len(excess)) + 0.01)


def _slabs(du: np.ndarray, dv: np.ndarray, cu: float, cv: float, half: float) -> tuple[np.ndarray, np.ndarray]:
    """Distances along rays (du, dv) from the origin at which they enter and leave the axis-aligned
    square of side 2 half about (cu, cv); entry > exit where a ray misses it."""
    u1, u2 = (cu - half) / du, (cu + half) / du
    v1, v2 = (cv - half) / dv, (cv + half) / dv
    t_in = np.maximum(np.minimum(u1, u2), np.minimum(v1, v2))
    t_out = np.minimum(np.maximum(u1, u2), np.maximum(v1, v2))
    return np.nan_to_num(t_in, nan=np.inf), np.nan_to_num(t_out, nan=-np.inf)


def column_from_heading(segs: Segments, room: Room, heading: float, config: PerceptionConfig,
                        trusted: bool = False) -> Column | str:
    """North without the column, for a car whose heading is known from the last scans: the walls fix
    the heading up to a quarter turn and `heading` picks the quarter. 'hint_off' if it lies off all
    four by more than HINT_TOLERANCE (the walls are fitted far closer than that: the heading is
    off); 'no_column' if the scan sees past the column's place (it is not there, or one ray slipped
    past its edge; part of it may show), or has no return towards it at all, unless the heading is
    `trusted` (`HeadingTracker.agrees`). Far off, the column's silhouette less an edge's precision is
    narrower than the A1's 1.15° between samples, and a far return may not come back: in the 10 x 8 m
    room 4 in 10 of the cars' scans with a hint had no return there, and a car in motion stopped on
    each. Such a scan says nothing for or against the heading, so it takes the heading only from a
    tracker whose scans have not contradicted it. The column's returns (if any) are kept out of the cars."""
    north = hint_north(room, heading)
    if north is None:
        return "hint_off"
    centre = _predicted(room, north, config)
    if centre is None:
        return Column(north, None, np.empty(0, dtype=int), seen=False)
    past = _seen_past(segs, room, centre, config)
    if past or (past is None and not trusted):
        return "no_column"
    return _placed(segs, room, north, centre, config)


def column_by_corners(segs: Segments, room: Room, config: PerceptionConfig) -> Column | str:
    """North without the column and without a known heading: the column stands in one corner, so
    if the scan sees past where it would stand for three of the four ways the walls can face, the
    fourth is north, the column hidden there ('no_column' unless exactly one is left). A corner
    whose place the scan does not see at all is left, not ruled out."""
    left = []
    for north in range(4):
        centre = _predicted(room, north, config)
        if centre is None or not _seen_past(segs, room, centre, config):
            left.append((north, centre))
    if len(left) != 1:
        return "no_column"
    north, centre = left[0]
    if centre is None:
        return "no_column"
    return _placed(segs, room, north, centre, config)


def _seen_past(segs: Segments, room: Room, centre: tuple[float, float], config: PerceptionConfig) -> bool | None:
    """Whether a return passes through where the walls put the column (None: no return towards it)."""
    c, s = math.cos(room.orientation), math.sin(room.orientation)
    x, y = c * centre[0] - s * centre[1], s * centre[0] + c * centre[1]  # body frame
    distance = math.hypot(x, y)
    # Within its silhouette, less an edge's precision: a beam across its edge may return a distance
    # in between (the beam is 0.6° wide, the column 3° at 5 m).
    half_width = math.atan2(config.column_size / 2, distance) - ANGLE_SIGMA * segs.step
    beside = np.abs((segs.angle - math.atan2(y, x) + math.pi) % TWO_PI - math.pi) <= half_width
    if not beside.any():
        return None
    # Returns on the column's part that shows are at its faces; one beyond its far side sees past it.
    return bool((segs.distance[beside] > distance + config.column_size / 2 + PAST_MARGIN).any())


def _placed(segs: Segments, room: Room, north: int, centre: tuple[float, float], config: PerceptionConfig) -> Column:
    """The column where the walls put it, not seen: its returns (if any) kept out of the cars."""
    half = config.column_size / 2 + MAX_TOLERANCE
    inside = np.all(np.abs(room.to_room(segs.xy) - centre) <= half, axis=1)
    return Column(north, np.asarray(centre), np.flatnonzero(inside), seen=False)


def _predicted(room: Room, north: int, config: PerceptionConfig) -> tuple[float, float] | None:
    """Where the column stands (room frame) if room direction `north` is north; None without the north
    and east walls."""
    east = (north - 1) % 4
    to_north, to_east = float(room.offsets[north]), float(room.offsets[east])
    if not (math.isfinite(to_north) and math.isfinite(to_east)):
        return None
    # Plain floats: numpy's per-call cost is most of it for two numbers.
    n, e = to_north - config.column_from_north, to_east - config.column_from_east
    (nx, ny), (ex, ey) = _AXES_FLOAT[north], _AXES_FLOAT[east]
    return (n * nx + e * ex, n * ny + e * ey)


def _looks_like_the_column(segs: Segments, uv: np.ndarray, inside: np.ndarray, centre: np.ndarray,
                           half: float, sigma: float, config: PerceptionConfig) -> bool:
    """The returns lie on the column's faces that face the lidar, cover enough of its silhouette, and
    the surface stops at its edges.

    A piece of clutter or a car that happens to stand where the column would
    be in another corner has returns off those faces, too few of them, a face
    longer than the column's, or goes on beyond the square.
    """
    if inside[-1] - inside[0] + 1 != len(inside):
        return False  # the scan saw past something between its returns: two objects, not one column
    n = len(segs.distance)
    same_depth = min(0.1 + STEP_SIGMAS * sigma, 0.25)
    distance = segs.distance
    # Standing in front of its background: past either end the surface does not go on at its depth for
    # two more returns (one may be a mixed pixel, at any depth in between).
    for end, step in ((inside[0], -1), (inside[-1], 1)):  # two returns each: plain floats
        here = distance[end]
        if (abs(distance[(end + step) % n] - here) < same_depth
                and abs(distance[(end + 2 * step) % n] - here) < same_depth):
            return False
    # Nor does it go on for one, if that makes a face longer than the column's: at the real A1's
    # 1.15° a sample is 4 cm at 2 m, and a car's side where the column would be overhangs by less.
    ends = [(end + step) % n for end, step in ((inside[0], -1), (inside[-1], 1))
            if abs(distance[(end + step) % n] - distance[end]) < same_depth]
    points = uv[np.concatenate([inside, ends]).astype(int)]
    side = np.sign(centre)
    gaps = np.abs(points - (centre - side * half))  # to each facing face's line
    face = gaps.argmin(axis=1)
    rows = np.arange(len(points))
    # Across a face the distance noise decides; along it the angle, which is precise: no return lies
    # past the column's end by more than a sample's spacing.
    along = np.abs(points[rows, 1 - face] - centre[1 - face])
    spacing = float(segs.distance[inside].sum()) / len(inside) * segs.step  # the mean: ndarray.mean costs more
    if (along > half + 0.03 + spacing + sigma).any():  # the walls place the column to about sigma
        return False
    # Nor is a face's run of returns longer than the column (the noise and an edge's precision allowed:
    # the returns lie on the face, whatever their spacing), wherever the walls put it: a car's side
    # where the column would be is 0.45 m long.
    for axis in (0, 1):
        run = points[face == axis, 1 - axis]
        if len(run) > 1 and run.max() - run.min() > config.column_size + ANGLE_SIGMA * spacing + 2 * sigma:
            return False
    on_faces = np.count_nonzero(gaps[:len(inside)].min(axis=1) <= 2.5 * sigma + 0.01)  # to the nearer face
    if on_faces < max(config.column_min_points, 0.8 * len(inside)):
        return False
    # The corners' bearings from the first one's (the column spans less than half a turn); plain floats.
    x, y = float(centre[0]), float(centre[1])
    first = math.atan2(y + half, x + half)
    relative = [(math.atan2(y + dy, x + dx) - first + math.pi) % TWO_PI - math.pi
                for dx, dy in ((half, half), (-half, half), (-half, -half), (half, -half))]
    width = max(relative) - min(relative)
    seen = segs.angle[inside[-1]] - segs.angle[inside[0]] + segs.step  # contiguous, increasing angles
    return seen >= MIN_COVERAGE * width


def _fit(points: np.ndarray, sigma: np.ndarray, predicted: np.ndarray,
         half: float) -> tuple[np.ndarray, np.ndarray, float]:
    """The centre from the visible faces: each face's median position, half a side further away;
    each axis' face's weight, 1/variance (m^-2): the sum of its returns' 1/sigma^2; and the returns'
    mean squared distance to their face's median, in their sigma^2 (the fitted faces' returns).

    Each return's own noise (`sigma`), not the noise at the column's centre: the A1's noise steps
    from 0.5 mm to 1 % at 1.5 m, and a column whose centre is just beyond that has its faces, the
    returns, within it (a car 1.55 m from the centre saw faces 3 times as precise as the centre's
    noise said, and took the true column for a possible look-alike)."""
    centre = predicted.copy()
    side = np.sign(predicted)  # the visible face on each axis is the one nearer the lidar
    # Each return belongs to the face it is nearer to (distance to the face's line).
    gaps = np.abs(points - (predicted - side * half))
    on_face = [gaps[:, 0] <= gaps[:, 1], gaps[:, 1] < gaps[:, 0]]
    squares, fitted = 0.0, 0
    for axis, on in enumerate(on_face):
        if on.any() and abs(predicted[axis]) > half:
            returns = points[on, axis]
            face = np.sort(returns)  # its median: np.median's overhead is most of the cost
            middle = len(face) // 2
            median = face[middle] if len(face) % 2 else (face[middle - 1] + face[middle]) / 2
            centre[axis] = median + side[axis] * half
            squares += float((((returns - median) / sigma[on]) ** 2).sum())
            fitted += len(returns)
    precision = 1 / sigma ** 2
    return centre, np.array([precision[on_face[0]].sum(), precision[on_face[1]].sum()]), squares / max(fitted, 1)
