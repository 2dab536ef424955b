"""Scan sources and helpers shared by the lidar tests."""

from __future__ import annotations

import numpy as np

from carbot.world import RawScan


class CircleRoom:
    """A lidar at the centre of a round room: every sample returns `radius_mm`; 2000 samples/s at `rate_hz`."""

    def __init__(self, radius_mm: float = 2000.0, rate_hz: float = 5.5):
        self.radius_mm = radius_mm
        self.n = round(2000 / rate_hz)

    def next_revolution(self) -> RawScan:
        angle = (np.arange(self.n) + 0.5) * 360.0 / self.n
        return RawScan(np.full(self.n, 15), angle, np.full(self.n, self.radius_mm), self.n / 2000.0)


def expected_raw(scan: RawScan) -> list[tuple[int, float, float]]:
    """What rplidar decodes from the fake's nodes for `scan`: iter_scans tuples after the 1/64° and 1/4 mm steps."""
    angle = np.floor(scan.angle_deg * 64) / 64
    distance = np.round(scan.distance_mm * 4) / 4
    return [(int(q), float(a), float(d)) for q, a, d in zip(scan.quality, angle, distance) if d > 0]
