"""The room's walls: its orientation, and the outermost wall in each of its four directions.

A rectangular room's walls are all parallel or perpendicular, so their
direction is known modulo 90°. Every short run of returns (a window of
neighbours spanning a few degrees) that lies on a straight line votes for
its direction modulo 90°, weighted by how precisely it gives it; the peak of
the votes is the room's orientation, robust to clutter and cars, which are
short and point anywhere. Windows along that orientation are wall
candidates; along each of the four directions the wall is the outermost line
with enough returns (nothing is seen beyond a wall), or one in front of it that
all seen beyond is seen through one opening in (an open door). Each wall's offset is the
mean of its inliers, and the orientation is refined by least squares over
all the walls' inliers jointly (a rotation that makes every wall straightest).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from carbot.perception.config import PerceptionConfig
from carbot.perception.segment import Segments

WINDOW_ANGLE = math.radians(4.0)  # a local line window spans about this angle...
MIN_WINDOW = 5                     # ...and at least this many returns
VOTE_BIN = math.radians(1.0)
_VOTE_BINS = int(round(np.pi / 2 / VOTE_BIN))
_SMOOTH = np.array([0.5, 1.0, 1.0, 1.0, 0.5])
ALIGN_TOLERANCE = math.radians(3.0)  # a window this close to the room's axes (plus its own uncertainty) is aligned
WALL_BIN = 0.10         # m: histogram bin of line offsets
MIN_WALL_LENGTH = 0.5   # m of wall seen, at least
OPENING = (0.4, 2.0)    # m: how much of a wall the room beyond seen through an opening in it (a door) spans: a
#                         door is 0.7-1 m wide, some of it hidden seen from far off at a slant
OPENING_DEPTH = 0.8     # m: what is seen through it stands at least this far behind the wall (a box along a
#                         wall stands out from it by 0.6 m at most, a corridor or a room is deeper)
JAMB = 0.10             # m: the wall's returns this near the opening's ends are the jambs
DOOR_WALL_DENSITY = 15.0  # returns a radian, at least, on a wall with a door: the A1 samples every 0.02 rad, half
#                           no-returns (walls: 30-45); a line of scattered returns off different things has 6-8
OPENED_AT_LEAST = 0.6   # m from the lidar: nearer, all the room behind a line of clutter crosses it in a short gap


@dataclass(frozen=True, eq=False)
class Room:
    """The room frame: u along `orientation` (body frame, rad), v 90° CCW from it.

    `offsets[k]` is the distance (m) from the lidar to the wall in direction
    orientation + k·90° (k = 0..3), NaN where none was found; `inliers` the
    indices of the walls' returns, `wall` which wall each is on (sorted by it).
    """

    orientation: float
    offsets: np.ndarray
    wall: np.ndarray
    inliers: np.ndarray
    doors: tuple[int, ...] = ()  # the directions whose wall has an open door, the room behind seen through it

    def to_room(self, xy: np.ndarray) -> np.ndarray:
        c, s = math.cos(self.orientation), math.sin(self.orientation)  # a float: math is cheaper
        return xy @ np.array([[c, -s], [s, c]])


def find_walls(segs: Segments, config: PerceptionConfig, doors: bool = False) -> Room | None:
    """The room frame and its walls, or None if no straight walls are seen; with `doors`, a wall may
    have an open door in it (`_opened_walls`), which costs more."""
    window = _line_windows(segs, config)
    if window is None:
        return None
    start, direction, precision, size = window
    orientation = _vote(direction, precision)
    if orientation is None:
        return None
    # Each window's direction in quarter turns from the room's axes: the nearest axis, and how far from it.
    quarters = (direction - orientation) * (2 / np.pi)
    axis = np.rint(quarters)
    aligned = np.abs(quarters - axis) < (ALIGN_TOLERANCE + 2 / np.sqrt(precision)) * (2 / np.pi)
    # Which points lie in an aligned window, and which way that window runs (0: along u, 1: along v).
    along = axis.astype(int) & 1
    n = len(segs.distance)
    # Mark the returns of every aligned window by a running count of windows, both kinds at once
    # (row `kind` of a 2 x (n + size + 1) count): one bincount each for windows' starts and ends.
    width = n + size + 1
    first = start[aligned] + along[aligned] * width
    count = np.bincount(first, minlength=2 * width) - np.bincount(first + size, minlength=2 * width)
    covered = count.reshape(2, width).cumsum(axis=1)[:, :n + size] > 0
    ring = covered[:, :n].copy()
    ring[:, :size] |= covered[:, n:]  # windows running past the last return wrap round to the first
    along_v, along_u = ring[1], ring[0] & ~ring[1]  # a return in windows of both kinds is along v

    room: Room | None = None
    # What does not depend on the orientation, once for both steps: each direction's kind of return
    # (directions x returns: a wall across +u runs along v, and so on) and three sigmas of each return's noise.
    kind, sigma3 = np.array([along_v, along_u, along_v, along_u]), 3 * segs.sigma
    opened: dict[int, float] | None = None if doors else {}  # the first step's doors are the second's
    for _ in range(2):  # least-squares steps from the vote's orientation, the inliers again in each frame
        room, opened = _outer_walls(segs, kind, sigma3, orientation, config, opened)
        if room is None:
            return None
        orientation = room.orientation + _rotation_correction(segs, room)
    assert room is not None  # the loop ran
    # The last step is a small fraction of a degree: the same inliers, the offsets hardly move.
    return Room(float(orientation), room.offsets, room.wall, room.inliers, tuple(sorted(opened or ())))


def _line_windows(segs: Segments, config: PerceptionConfig):
    """Windows of consecutive returns lying on a line: (first index, direction, 1/variance of it, size).

    Windows run across segment cuts (the scan wraps round too): a wall seen
    at a slant far away is cut into short segments, but its returns still lie
    on a line, while a window across a real jump in depth does not.
    """
    n = len(segs.distance)
    size = max(MIN_WINDOW, int(round(WINDOW_ANGLE / max(segs.step, 1e-6))))
    if n < 2 * size:
        return None
    ring = np.concatenate([segs.xy, segs.xy[:size - 1]])
    x, y = ring.T
    # Running sums of x, y, x², y², xy; window i holds returns i .. i + size - 1.
    sums = np.zeros((5, len(ring) + 1))
    np.cumsum(np.array([x, y, x * x, y * y, x * y]), axis=1, out=sums[:, 1:])  # np.array: np.stack is slower
    means = (sums[:, size:size + n] - sums[:, :n]) / size  # of x, y, x², y², xy; all rows at once, fewer calls
    cxx, cyy, cxy = means[2:] - means[[0, 1, 0]] * means[[0, 1, 1]]
    # The scatter's eigenvalues: their mean, plus and minus half their difference.
    mean, difference, twice_cxy = (cxx + cyy) / 2, cxx - cyy, 2 * cxy
    spread = np.hypot(difference, twice_cxy) / 2
    major, minor = mean + spread, mean - spread
    start = np.arange(n)
    middle = size // 2  # each window's middle return's noise (the scan wraps round)
    sigma = np.concatenate([segs.sigma[middle:], segs.sigma[:middle]])
    angle = np.concatenate([segs.angle, segs.angle[:size - 1] + 2 * np.pi])
    contiguous = angle[size - 1:size - 1 + n] - angle[:n] <= (size + 1) * segs.step
    straight = contiguous & (np.sqrt(np.maximum(minor, 0.0)) < 2.5 * sigma) & (major > 0)
    if not straight.any():
        return None
    direction = 0.5 * np.arctan2(twice_cxy, difference)
    # Variance of a fitted line's direction: sigma^2 / (n * variance along it).
    precision = size * major / sigma ** 2
    return start[straight], direction[straight], precision[straight], size


def _vote(direction: np.ndarray, precision: np.ndarray) -> float | None:
    """The direction modulo 90° with the most weight, refined by the weighted mean around it.

    Only roughly right is needed (to pick the walls' inliers); the walls' least
    squares refine it, so no single precise window, a car's side close by, may sway it.
    """
    bins = _VOTE_BINS
    folded = np.mod(direction, np.pi / 2)
    weight = np.log1p(precision)  # precise windows count more, but no single one decides
    votes = np.bincount((folded / VOTE_BIN).astype(int) % bins, weights=weight, minlength=bins)
    # Smoothed over +-2 bins, round the circle (the votes are modulo 90°).
    smooth = np.convolve(np.concatenate([votes[-2:], votes, votes[:2]]), _SMOOTH, mode="valid")
    peak = (smooth.argmax() + 0.5) * VOTE_BIN
    apart = np.abs(folded - peak)  # modulo 90°: near 0 or near 90°
    near = (apart < 3 * VOTE_BIN) | (apart > np.pi / 2 - 3 * VOTE_BIN)
    if not near.any():
        return None
    # The weighted circular mean of the directions modulo 90° (angles times four).
    weight, four = weight[near], 4 * folded[near]
    return math.atan2(float(weight @ np.sin(four)), float(weight @ np.cos(four))) / 4


def _outer_walls(segs: Segments, kind: np.ndarray, sigma3: np.ndarray, orientation: float,
                 config: PerceptionConfig, doors: dict[int, float] | None) -> tuple[Room | None, dict[int, float]]:
    """The outermost line of aligned returns in each of the room frame's four directions, all four at once;
    `kind[k]`: which returns are of the kind a wall in direction k is made of, `sigma3` 3 sigmas of noise.
    `doors`: the walls with an open door (direction: the wall's line), None to look for them, {} for none;
    returned with the room."""
    c, s = math.cos(orientation), math.sin(orientation)
    uv = segs.xy @ np.array([[c, -s], [s, c]])
    # Row k: each return's coordinate towards direction k (+u, +v, -u, -v). A wall across +u runs along v
    # (`kind`), and so on; its candidates, (k, index) sorted by k, are the aligned returns on its side.
    coordinate = np.concatenate([uv.T, -uv.T])  # contiguous rows: numpy is slower on strided ones
    candidate = kind & (coordinate > 0)
    wall, index = candidate.nonzero()
    if len(index) == 0:
        return None, {}
    value, noise3 = coordinate[candidate], sigma3[index]  # a mask picks them in nonzero's order, faster
    found = _outermost_lines(wall, value, config.wall_min_points)
    close = np.abs(value - found[wall]) < WALL_BIN + noise3
    # A door: what is seen through it (a corridor's end wall) may be the outermost line, not the room's wall.
    # Tried only where something stands that far behind, and for a line in front of the outermost only if
    # the outermost, seen from here, fits through a door's width of it: the usual line in front of a
    # wall, a box's face, has the wall seen past it far wider.
    if doors is None:
        doors = {}
        door_walls, door_lines = _door_lines(wall, value, config.wall_min_points, found)
        extent = np.array(_extent(uv[index[close], 1 - wall[close] % 2], np.bincount(wall[close], minlength=4)))
        deep = coordinate.max(axis=1)[door_walls] >= door_lines + OPENING_DEPTH
        narrow = (door_lines == found[door_walls]) | (extent[door_walls] * door_lines / found[door_walls] <= OPENING[1])
        if np.any(deep & narrow):
            def on_wall(k: int, line: float) -> np.ndarray:
                return np.sort(uv[index[(wall == k) & (np.abs(value - line) < WALL_BIN + noise3)], 1 - k % 2])

            tried = deep & narrow
            doors = _opened_walls(door_walls[tried], door_lines[tried], coordinate, uv.T[[1, 0, 1, 0]], sigma3,
                                  on_wall, config.wall_min_points)
    if doors:
        for k, line in doors.items():
            found[k] = line
        close = np.abs(value - found[wall]) < WALL_BIN + noise3
    on_line = wall[close]  # the mean of the returns close to each line: bincounts of those alone, cheaper
    offset = np.bincount(on_line, weights=value[close], minlength=4) / np.maximum(np.bincount(on_line, minlength=4), 1)
    close = np.abs(value - offset[wall]) < 0.02 + noise3
    wall, index, value = wall[close], index[close], value[close]
    count = np.bincount(wall, minlength=4)
    length = _extent(uv[index, 1 - wall % 2], count)
    # Nothing is seen beyond a wall: with returns well past it, this line is clutter and the wall unseen.
    beyond = (coordinate > (offset + 0.1)[:, None] + sigma3).sum(axis=1)  # count_nonzero(axis) is slower
    # Four walls: plain numbers, where numpy's per-call cost is all of it. All seen beyond a wall with a
    # door is seen through the opening (`_opened_walls`).
    min_points, counts = config.wall_min_points, count.tolist()
    valid = [math.isfinite(line) and points >= min_points and seen >= MIN_WALL_LENGTH
             and (k in doors or past < min_points)
             for k, (line, points, seen, past) in enumerate(zip(found.tolist(), counts, length, beyond.tolist()))]
    if sum(valid) < 2:
        return None, doors
    # The inliers are within the noise: no outliers left.
    sums = np.bincount(wall, weights=value, minlength=4).tolist()
    offsets = np.array([total / max(points, 1) if ok else math.nan for total, points, ok in zip(sums, counts, valid)])
    keep = np.array(valid)[wall]
    return Room(float(orientation), offsets, wall[keep], index[keep]), doors


def _extent(along: np.ndarray, count: np.ndarray) -> list[float]:
    """How far along each of the four walls its returns reach (max - min; 0 where none): `along` where
    along its wall each return lies, the returns sorted by wall, `count` how many each wall has."""
    counts = count.tolist()  # four walls: plain numbers
    first = [sum(counts[:k]) for k, points in enumerate(counts) if points]  # each wall's returns are one run
    if not first:
        return [0.0] * 4
    reach = iter((np.maximum.reduceat(along, first) - np.minimum.reduceat(along, first)).tolist())
    return [next(reach) if points else 0.0 for points in counts]


def _enough(wall: np.ndarray, value: np.ndarray, min_points: int) -> np.ndarray:
    """Per wall (rows), the bins of WALL_BIN whose candidates (`wall`, positive `value`) with the next
    bin's are at least `min_points`: bin b holds a line at (b + 1) * WALL_BIN, the middle of the two."""
    bins = (value / WALL_BIN).astype(int)  # positive: truncation is the floor
    width = int(bins.max()) + 2  # bins 0..max, and one past
    counts = np.bincount(wall * width + bins, minlength=4 * width).reshape(4, width)
    return counts[:, :-1] + counts[:, 1:] >= min_points  # a wall straddling two bins counts whole


def _outermost_lines(wall: np.ndarray, value: np.ndarray, min_points: int) -> np.ndarray:
    """Per wall, the largest offset at which at least `min_points` of its candidates (`wall`, positive
    `value`) lie within a bin or two; NaN where there is none."""
    enough = _enough(wall, value, min_points)
    # Each wall's last bin with enough, -1 for none: a row's max costs a fraction of argmax on reversed rows.
    last = np.where(enough, np.arange(enough.shape[1]), -1).max(axis=1)
    return np.where(last >= 0, (last + 1) * WALL_BIN, np.nan)


def _door_lines(wall: np.ndarray, value: np.ndarray, min_points: int, outermost: np.ndarray):
    """The lines that may be a room's wall with a door in it (their walls, offsets; by wall, innermost
    first): those OPENING_DEPTH or more in front of the `outermost`, and the outermost (seen through, a
    deeper room may show too few returns to make a line); OPENED_AT_LEAST from the lidar or more."""
    enough = _enough(wall, value, min_points)
    ends = enough.copy()  # a run of bins with enough is one line: its outer end stands for it
    ends[:, :-1] &= ~enough[:, 1:]
    walls, end = ends.nonzero()
    offsets = (end + 1) * WALL_BIN
    behind = outermost[walls]
    tried = ((offsets <= behind - OPENING_DEPTH) | (offsets == behind)) & (offsets >= OPENED_AT_LEAST)
    return walls[tried], offsets[tried]


def _opened_walls(walls: np.ndarray, lines: np.ndarray, coordinate: np.ndarray, along: np.ndarray,
                  sigma3: np.ndarray, on_wall: Callable[[int, float], np.ndarray], min_points: int) -> dict[int, float]:
    """Of the `lines` (`walls`: which direction each is in; by wall, innermost first), per direction the
    innermost that everything seen beyond in that direction is seen through one opening in: a wall with
    a door, the room behind it seen through.

    `coordinate[k]`, `along[k]`: every return's offset towards direction k and place along its walls,
    `sigma3` its noise; `on_wall(k, line)`: where along it the line's returns lie. A ray to a return
    beyond the line crosses it at `along * line / coordinate`: the crossings of all of them are one
    opening if they span as much as a door (OPENING), none of the line's returns lies within it, and
    it lies within the line's returns seen or next to them (a jamb; the other may be hidden behind a car).
    The line is a wall's: dense (DOOR_WALL_DENSITY), not returns off different things that line up. A box
    along a wall is no such line: the wall seen beyond it stands less than OPENING_DEPTH behind it.
    """
    offset = coordinate[walls]  # lines x returns, all at once: the usual scan has a handful and no door
    far = offset > (lines + 0.1)[:, None] + sigma3
    deep = np.where(far, offset, -np.inf).max(axis=1) >= lines + OPENING_DEPTH
    crossing = np.divide(along[walls] * lines[:, None], offset, out=np.zeros_like(offset), where=far)
    lo, hi = np.where(far, crossing, np.inf).min(axis=1), np.where(far, crossing, -np.inf).max(axis=1)
    opened: dict[int, float] = {}
    # The usual line in front of a wall fails here: the wall is seen past it, more than a door's width.
    for k, line, through, start, end in zip(walls.tolist(), lines.tolist(), deep.tolist(), lo.tolist(), hi.tolist()):
        if k in opened or not through or not OPENING[0] <= end - start <= OPENING[1]:
            continue
        on = on_wall(k, line)
        seen_over = math.atan2(on[-1], line) - math.atan2(on[0], line) if len(on) else 0.0  # rad, from the lidar
        if (len(on) >= min_points and on[-1] - on[0] >= MIN_WALL_LENGTH and len(on) >= DOOR_WALL_DENSITY * seen_over
                and not np.any((on > start + JAMB) & (on < end - JAMB))
                and start <= on[-1] + JAMB and end >= on[0] - JAMB):
            opened[k] = line
    return opened


def _rotation_correction(segs: Segments, room: Room) -> float:
    """The small rotation (rad) that makes the walls' inliers straightest, by weighted least squares.

    Rotating the frame by d moves a return on a wall of constant v to
    v - d·u, and one on a wall of constant u to u + d·v. All walls at once:
    each return is centred on its own wall's weighted mean.
    """
    wall, idx = room.wall, room.inliers
    if len(idx) < 2:
        return 0.0
    uv = room.to_room(segs.xy[idx])
    w = 1.0 / segs.sigma[idx] ** 2
    total = np.maximum(np.bincount(wall, weights=w, minlength=4), 1e-12)
    u = uv[:, 0] - (np.bincount(wall, weights=w * uv[:, 0], minlength=4) / total)[wall]
    v = uv[:, 1] - (np.bincount(wall, weights=w * uv[:, 1], minlength=4) / total)[wall]
    constant_v = wall % 2 == 1  # walls across +v or -v
    numerator = np.dot(np.where(constant_v, w, -w), u * v)
    denominator = np.dot(w, np.where(constant_v, u * u, v * v))
    return float(numerator / denominator) if denominator > 0 else 0.0
