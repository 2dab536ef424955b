"""Segmentation: the scan cut into runs of returns from one surface each.

Two neighbouring returns belong to one surface unless the gap between them is
larger than the sensor could produce on one surface: three standard
deviations of the distance noise (1 % of the range far away, so the threshold
grows with distance), plus the spacing of samples on a surface seen head-on,
plus an allowance for surfaces seen at a slant that is capped, so that a car
standing a few decimetres in front of a wall still comes apart from it at 6 m.
A slanted surface far away may split; walls are found from the pieces
(`walls.py`) and a car's slanted side has one or two returns there anyway.
A run of missing samples (nothing within range) always cuts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from carbot.angles import TWO_PI
from carbot.perception.config import PerceptionConfig
from carbot.perception.scan import Points

SLANT_ALLOWANCE = 0.12  # m: cap of the extra gap allowed between samples on a slanted surface
SLANT_FACTOR = 5.0      # the gap on a surface seen at ~11° from grazing is 5x the head-on spacing
MISSING_STEPS = 3.0     # a gap of more than this many sample steps without returns cuts
STEP_SIGMAS = 3 * math.sqrt(2)  # a step in depth between two returns off one surface: 3 sigmas of their difference


@dataclass(frozen=True, eq=False)
class Segments:
    """The points rolled so that index 0 starts a segment, with unwrapped, increasing angles.

    Segment s holds points starts[s]:ends[s]. `label[i]` is point i's segment.
    `before[s]` / `after[s]`: distance (m) of the return just outside the
    segment's first / last point (inf if there is a gap of missing samples).
    """

    angle: np.ndarray
    distance: np.ndarray
    xy: np.ndarray
    starts: np.ndarray
    ends: np.ndarray
    label: np.ndarray
    before: np.ndarray
    after: np.ndarray
    sigma: np.ndarray  # each return's distance noise (m), from the config's model
    step: float        # the typical angle between two samples (rad)

    @property
    def sizes(self) -> np.ndarray:
        return self.ends - self.starts


def segment(points: Points, config: PerceptionConfig) -> Segments:
    """Cut the scan (Points sorted by angle) into segments, round the full circle."""
    n = len(points)
    angle, distance, xy = points.angle, points.distance, points.xy
    # Gap from each point to the next, the last wrapping round to the first.
    # (np.diff, np.median and an index array cost several times the arithmetic they do here.)
    gap_angle = np.empty(n)
    gap_angle[:-1] = angle[1:] - angle[:-1]
    gap_angle[-1] = angle[0] + TWO_PI - angle[-1]
    step = _median(gap_angle)
    dxy = np.concatenate([xy[1:], xy[:1]]) - xy
    dx, dy = dxy[:, 0], dxy[:, 1]
    gap = np.sqrt(dx * dx + dy * dy)  # np.hypot is several times slower
    near = np.minimum(distance, np.concatenate([distance[1:], distance[:1]]))
    spacing = near * gap_angle
    plain = STEP_SIGMAS * config.noise(near) + spacing  # the most one surface seen head-on gives
    threshold = plain + np.minimum(SLANT_FACTOR * spacing, SLANT_ALLOWANCE)
    missing = gap_angle > MISSING_STEPS * max(step, 1e-6)
    cut = (gap > threshold) | missing
    cut |= _mixed_edges(distance, gap > plain, cut, missing)

    if cut.any():
        # Roll so that the first point starts a segment; angles past the wrap go on above 2 pi.
        # A rotation is two slices' copies: cheaper than an index array.
        first = int(cut.nonzero()[0][-1] + 1) % n
        angle = np.concatenate([angle[first:], angle[:first] + TWO_PI])
        distance, xy, cut, missing = (np.concatenate([a[first:], a[:first]]) for a in (distance, xy, cut, missing))
        ends = cut.nonzero()[0] + 1
    else:  # one surface all round: a single segment
        ends = np.array([n])
    starts = np.concatenate([[0], ends[:-1]])
    label = np.arange(len(starts)).repeat(ends - starts)

    # The returns just outside each segment, inf across a gap of missing samples.
    after = np.where(missing[ends - 1], np.inf, distance[ends % n])
    before = np.where(missing[starts - 1], np.inf, distance[starts - 1])
    return Segments(angle, distance, xy, starts, ends, label, before, after, config.noise(distance), step)


def _mixed_edges(distance: np.ndarray, off: np.ndarray, cut: np.ndarray, missing: np.ndarray) -> np.ndarray:
    """Cuts that leave a mixed pixel on its own: a return at a depth edge (cut from one neighbour),
    between its two neighbours' distances and off the other more than one surface allows (`off`:
    from each point to the next). Its beam fell on both surfaces; kept at the end of a car's
    returns, it moves the side the fit places (by a car's width, at the edge of a car half hidden)."""
    n = len(distance)
    edge = (cut & ~missing).nonzero()[0]  # a depth edge between edge and edge + 1
    more = np.zeros(n, dtype=bool)
    if not len(edge):
        return more
    # Indices, not np.roll: a scan has a few dozen edges, and rolling every array costs more.
    # The return after each edge and the one before it, its surface's next return (`inner`), the return
    # across the edge (`outer`) and the gap between it and its surface's (`link`).
    after = (edge + 1) % n
    for point, inner, outer, link in (after, (edge + 2) % n, edge, after), (edge, edge - 1, after, edge - 1):
        between = (distance[outer] - distance[point]) * (distance[point] - distance[inner]) > 0
        more[link[between & off[link] & ~cut[link]]] = True
    return more


def _median(values: np.ndarray) -> float:
    """np.median's value, by a partial sort (np.median's own overhead is most of its cost here)."""
    n = len(values)
    if n % 2:
        return float(np.partition(values, n // 2)[n // 2])
    low, high = np.partition(values, (n // 2 - 1, n // 2))[n // 2 - 1:n // 2 + 1]
    return float((low + high) / 2)


def split(segs: Segments, cut: np.ndarray) -> Segments:
    """The segments cut further after every point where `cut` is True (the points stay as they are)."""
    old_end = np.zeros(len(segs.distance), dtype=bool)
    old_end[segs.ends - 1] = True
    ends = (old_end | cut).nonzero()[0] + 1  # the last point always ends a segment
    starts = np.concatenate([[0], ends[:-1]])
    label = np.arange(len(starts)).repeat(ends - starts)
    # A new end's outside return is its neighbour on the same surface; an old end keeps its own (inf across
    # a gap). An old start follows an old end (the first point follows the last, an end).
    after = np.where(old_end[ends - 1], segs.after[segs.label[ends - 1]], segs.distance[ends % len(old_end)])
    before = np.where(old_end[starts - 1], segs.before[segs.label[starts]], segs.distance[starts - 1])
    return Segments(segs.angle, segs.distance, segs.xy, starts, ends, label, before, after, segs.sigma, segs.step)
