"""A scan as perception takes it: valid returns, body frame, sorted by angle.

The library's input is the body frame (docs/design.md §1): angle in radians,
counter-clockwise from the car's forward axis, distance in metres, and the
return's quality (0 = no return). `carbot.sensors.SensorSpec.body_frame` is
the one conversion from the device's clockwise degrees and millimetres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from carbot.angles import TWO_PI, wrap
from carbot.perception.config import PerceptionConfig


@dataclass(frozen=True, eq=False)
class Points:
    """Valid returns sorted by angle; xy in the body frame (m)."""

    angle: np.ndarray     # rad, in [-pi, pi), increasing
    distance: np.ndarray  # m
    xy: np.ndarray        # n x 2

    def __len__(self) -> int:
        return len(self.angle)


def prepare(angle, distance, quality, config: PerceptionConfig) -> Points | str:
    """The valid returns as Points, or a status naming why there is no scan to speak of.

    Invalid samples are dropped, not fatal: no return (quality or distance 0),
    NaN or infinite values, distances outside the range, and angles beyond two
    turns either way (a corrupt sample, not a direction).
    """
    try:
        angle = np.asarray(angle, dtype=float).ravel()
        distance = np.asarray(distance, dtype=float).ravel()
        quality = np.asarray(quality, dtype=float).ravel()
    except (TypeError, ValueError):
        return "bad_scan"
    if not (len(angle) == len(distance) == len(quality)):
        return "bad_scan"
    with np.errstate(invalid="ignore"):
        valid = (np.isfinite(distance) & np.isfinite(quality) & (quality > 0)
                 & (np.abs(angle) <= 2 * TWO_PI)  # False for NaN and infinities too
                 & (distance >= config.sensor.range_min) & (distance <= config.sensor.range_max))
    if np.count_nonzero(valid) < config.min_points:
        return "too_few_points"
    angle, distance = wrap(angle[valid]), distance[valid]
    # Sorting on (angle, distance) makes the result independent of the samples' order. A revolution
    # comes nearly sorted (two runs, split at the wrap), which a stable sort takes in one pass, ten
    # to twenty times faster than lexsort; equal angles (rare) need lexsort for their distances' order.
    order = np.argsort(angle, kind="stable")
    if not (angle[order[1:]] != angle[order[:-1]]).all():
        order = np.lexsort((distance, angle))
    angle, distance = angle[order], distance[order]
    xy = np.empty((len(angle), 2))  # filled column by column: np.column_stack costs more
    np.multiply(distance, np.cos(angle), out=xy[:, 0])
    np.multiply(distance, np.sin(angle), out=xy[:, 1])
    return Points(angle, distance, xy)
