"""The RPLiDAR A1M8 as every part of carbot sees it: its range, noise and mounting, and the driver's settings.

`SensorSpec` is declared once: the driver's `LidarConfig` and the world's
`A1M8Config` are sensor specs with settings of their own, and perception is
handed the spec of the lidar the car carries. No third-party import.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from carbot.angles import wrap
from carbot.config import setting


@dataclass(frozen=True)
class SensorSpec:
    range_min: float = setting(0.15, minimum=0.0, doc="closest distance (m) the device measures; nearer is dropped")
    range_max: float = setting(12.0, above=0.0, doc="farthest distance (m) the device measures; farther is dropped")
    near_range: float = setting(1.5, minimum=0.0, doc="below this distance (m) the noise is near_noise")
    near_noise: float = setting(0.0005, minimum=0.0, doc="standard deviation of a distance below near_range (m)")
    far_noise: float = setting(0.01, minimum=0.0, maximum=1.0,
                               doc="standard deviation beyond near_range, as a fraction of the distance")
    mount_yaw: float = setting(0.0, doc="angle (rad, CCW) from the car's forward axis to the lidar's 0° mark")

    def __post_init__(self) -> None:
        if self.range_min >= self.range_max:
            raise ValueError(f"range_min ({self.range_min}) must be smaller than range_max ({self.range_max})")

    def spec(self) -> SensorSpec:
        """The sensor spec alone, without the settings a subclass adds."""
        return SensorSpec(**{f.name: getattr(self, f.name) for f in fields(SensorSpec)})

    def noise(self, distance: np.ndarray) -> np.ndarray:
        """Standard deviation (m) of a distance measured at `distance` (m)."""
        return np.where(distance < self.near_range, self.near_noise, self.far_noise * distance)

    def body_frame(self, angle_deg, distance_mm) -> tuple[np.ndarray, np.ndarray]:
        """The device's angles (degrees, clockwise) and distances (mm) -> body angles (rad, CCW, wrapped
        to [-pi, pi)) and metres: the one conversion (docs/design.md §1: body = mount_yaw - lidar)."""
        angle = wrap(self.mount_yaw - np.radians(np.asarray(angle_deg, dtype=float)))
        return np.asarray(angle, dtype=float).reshape(-1), np.asarray(distance_mm, dtype=float).reshape(-1) / 1000.0


@dataclass(frozen=True)
class LidarConfig(SensorSpec):
    port: str = setting("/dev/ttyUSB0", doc="serial port of the lidar's USB adapter")
    baudrate: int = setting(115200, above=0, doc="the A1M8 talks at 115200 baud")
    read_timeout_s: float = setting(0.5, above=0.0, doc="a read that gets no bytes for this long is a stall")
    start_timeout_s: float = setting(3.0, above=0.0,
                                     doc="time after a start for the first complete revolution (motor spin-up)")
    stall_s: float = setting(1.0, above=0.0, doc="no complete revolution for this long while reading is a stall")
    lost_s: float = setting(0.45, above=0.0, maximum=5.0,
                            doc="no good scan for this long: state 'lost' (above one scan period)")
    backoff_min_s: float = setting(0.05, above=0.0, doc="wait before the second reconnect in a row; doubles")
    backoff_max_s: float = setting(1.0, above=0.0, doc="longest wait between reconnects")
    reset_wait_s: float = setting(2.0, minimum=0.0, doc="wait after a RESET while the core reboots")
    min_samples: int = setting(100, minimum=1, doc="fewest samples in a revolution (2000/s at 10 Hz is 200)")
    max_gap_deg: float = setting(10.0, above=0.0, maximum=360.0,
                                 doc="widest angle between consecutive samples, round to the next "
                                     "revolution's first (the device sends every sample, no-returns too)")
    backlog_bytes: int = setting(4000, minimum=5, doc="unread bytes beyond this mean we fell behind: resync")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.backoff_min_s > self.backoff_max_s:
            raise ValueError("backoff_min_s must not exceed backoff_max_s")
