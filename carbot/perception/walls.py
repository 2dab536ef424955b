"""The room's walls: its orientation, and the outermost wall in each of its four directions.

A rectangular room's walls are all parallel or perpendicular, so their
direction is known modulo 90°. Every short run of returns (a window of
neighbours spanning a few degrees) that lies on a straight line votes for
its direction modulo 90°, weighted by how precisely it gives it; the peak of
the votes is the room's orientation, robust to clutter and cars, which are
short and point anywhere. Windows along that orientation are wall
candidates; along each of the four directions the wall is the outermost line
with enough returns (nothing is seen beyond a wall). Each wall's offset is the
mean of its inliers, and the orientation is refined by least squares over
all the walls' inliers jointly (a rotation that makes every wall straightest).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from carbot.perception.config import PerceptionConfig
from carbot.perception.segment import Segments

WINDOW_ANGLE = np.radians(4.0)  # a local line window spans about this angle...
MIN_WINDOW = 5                   # ...and at least this many returns
VOTE_BIN = np.radians(1.0)
_VOTE_BINS = int(round(np.pi / 2 / VOTE_BIN))
_SMOOTH = np.array([0.5, 1.0, 1.0, 1.0, 0.5])
ALIGN_TOLERANCE = np.radians(3.0)  # a window this close to the room's axes (plus its own uncertainty) is aligned
WALL_BIN = 0.10         # m: histogram bin of line offsets
MIN_WALL_LENGTH = 0.5   # m of wall seen, at least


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

    def to_room(self, xy: np.ndarray) -> np.ndarray:
        c, s = math.cos(self.orientation), math.sin(self.orientation)  # a float: math is cheaper
        return xy @ np.array([[c, -s], [s, c]])


def find_walls(segs: Segments, config: PerceptionConfig) -> Room | None:
    """The room frame and its walls, or None if no straight walls are seen."""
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
    for _ in range(2):  # least-squares steps from the vote's orientation, the inliers again in each frame
        room = _outer_walls(segs, kind, sigma3, orientation, config)
        if room is None:
            return None
        orientation = room.orientation + _rotation_correction(segs, room)
    assert room is not None  # the loop ran
    # The last step is a small fraction of a degree: the same inliers, the offsets hardly move.
    return Room(float(orientation), room.offsets, room.wall, room.inliers)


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
    sx, sy, sxx, syy, sxy = sums[:, size:size + n] - sums[:, :n]
    mx, my = sx / size, sy / size
    cxx, cyy, cxy = sxx / size - mx * mx, syy / size - my * my, sxy / size - mx * my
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
                 config: PerceptionConfig) -> Room | None:
    """The outermost line of aligned returns in each of the room frame's four directions, all four at once;
    `kind[k]`: which returns are of the kind a wall in direction k is made of, `sigma3` 3 sigmas of noise."""
    c, s = math.cos(orientation), math.sin(orientation)
    uv = segs.xy @ np.array([[c, -s], [s, c]])
    # Row k: each return's coordinate towards direction k (+u, +v, -u, -v). A wall across +u runs along v
    # (`kind`), and so on; its candidates, (k, index) sorted by k, are the aligned returns on its side.
    coordinate = np.concatenate([uv.T, -uv.T])  # contiguous rows: numpy is slower on strided ones
    candidate = kind & (coordinate > 0)
    wall, index = candidate.nonzero()
    if len(index) == 0:
        return None
    value, noise3 = coordinate[candidate], sigma3[index]  # a mask picks them in nonzero's order, faster
    found = _outermost_lines(wall, value, config.wall_min_points)
    close = np.abs(value - found[wall]) < WALL_BIN + noise3
    offset = np.bincount(wall, weights=np.where(close, value, 0.0), minlength=4) / np.maximum(
        np.bincount(wall, weights=close, minlength=4), 1)
    close = np.abs(value - offset[wall]) < 0.02 + noise3
    wall, index, value = wall[close], index[close], value[close]
    count = np.bincount(wall, minlength=4)
    # The extent along each wall seen: its inliers are one run (sorted by wall), from count[:k].sum() on.
    along, seen = uv[index, 1 - wall % 2], count > 0
    first = (count.cumsum() - count)[seen]
    length = np.zeros(4)
    length[seen] = np.maximum.reduceat(along, first) - np.minimum.reduceat(along, first)
    # Nothing is seen beyond a wall: with returns well past it, this line is clutter and the wall unseen.
    beyond = (coordinate > (offset + 0.1)[:, None] + sigma3).sum(axis=1)  # count_nonzero(axis) is slower
    valid = (np.isfinite(found) & (count >= config.wall_min_points) & (length >= MIN_WALL_LENGTH)
             & (beyond < config.wall_min_points))
    if np.count_nonzero(valid) < 2:
        return None
    # The inliers are within the noise: no outliers left.
    offsets = np.where(valid, np.bincount(wall, weights=value, minlength=4) / np.maximum(count, 1), np.nan)
    keep = valid[wall]
    return Room(float(orientation), offsets, wall[keep], index[keep])


def _outermost_lines(wall: np.ndarray, value: np.ndarray, min_points: int) -> np.ndarray:
    """Per wall, the largest offset at which at least `min_points` of its candidates (`wall`, positive
    `value`) lie within a bin or two; NaN where there is none."""
    bins = (value / WALL_BIN).astype(int)  # positive: truncation is the floor
    width = int(bins.max()) + 2  # bins 0..max, and one past
    counts = np.bincount(wall * width + bins, minlength=4 * width).reshape(4, width)
    enough = counts[:, :-1] + counts[:, 1:] >= min_points  # a wall straddling two bins counts whole
    last = width - 2 - enough[:, ::-1].argmax(axis=1)
    return np.where(enough.any(axis=1), (last + 1) * WALL_BIN, np.nan)  # the middle of the two bins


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
