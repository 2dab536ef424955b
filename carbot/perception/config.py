"""Perception's settings: the lab's geometry (DESIGN.md 1) and the sensor's noise."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from carbot.config import setting


@dataclass(frozen=True)
class PerceptionConfig:
    car_length: float = setting(0.45, above=0.0, doc="outline of a car along its forward axis (m)")
    car_width: float = setting(0.30, above=0.0, doc="outline of a car across (m)")
    column_size: float = setting(0.30, above=0.0, doc="side of the square reference column (m)")
    column_from_north: float = setting(0.50, above=0.0, doc="the column's centre from the north wall (m)")
    column_from_east: float = setting(0.50, above=0.0, doc="the column's centre from the east wall (m)")
    mount_yaw: float = setting(0.0, doc="angle (rad, CCW) from the car's forward axis to the lidar's 0° mark")
    range_min: float = setting(0.15, above=0.0, doc="closer returns are ignored (m)")
    range_max: float = setting(12.0, above=0.0, doc="farther returns are ignored (m)")
    near_range: float = setting(1.5, minimum=0.0, doc="below this distance (m) the noise is near_noise")
    near_noise: float = setting(0.0005, minimum=0.0, doc="standard deviation of a distance below near_range (m)")
    far_noise: float = setting(0.01, minimum=0.0,
                               doc="standard deviation beyond near_range, a fraction of the distance")
    min_points: int = setting(20, minimum=1, doc="fewer valid returns than this: too_few_points")
    min_car_points: int = setting(3, minimum=2, doc="fewest returns that make a car")
    neighbour_range: float = setting(8.0, above=0.0, doc="cars farther than this (m) are not reported")
    wall_min_points: int = setting(5, minimum=3, doc="fewest returns that make a wall")
    column_min_points: int = setting(3, minimum=1, doc="fewest returns that make the column")

    def __post_init__(self) -> None:
        if self.range_min >= self.range_max:
            raise ValueError(f"range_min ({self.range_min}) must be smaller than range_max ({self.range_max})")
        if self.car_width > self.car_length:
            raise ValueError(f"car_width ({self.car_width}) must not exceed car_length ({self.car_length})")

    def noise(self, distance: np.ndarray) -> np.ndarray:
        """Standard deviation (m) of a distance measured at `distance`, floored at 5 mm for the model's slack."""
        sigma = np.where(distance < self.near_range, self.near_noise, self.far_noise * distance)
        return np.maximum(sigma, 0.005)

    def noise_at(self, distance: float) -> float:
        """`noise` of one distance, as a plain float (numpy's per-call cost is most of it for one)."""
        return max(self.near_noise if distance < self.near_range else self.far_noise * distance, 0.005)
