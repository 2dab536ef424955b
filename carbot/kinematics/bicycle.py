"""Kinematic bicycle model of a 1:10 car, integrated exactly for constant inputs.

With the steering angle held, the rear axle runs on a circle of radius
wheelbase / tan(steering) (a straight line at steering 0) and the whole body
turns rigidly about that circle's centre; so a step of any length is exact,
with no integration error to tune away. The state is the pose of the body's
centre (where the lidar sits, and what a Scene stores), plus the speed.

Speed follows the throttle as a first-order lag towards throttle * max_speed;
the distance covered under that lag has a closed form too, so `drive` is
exact for a constant throttle and steering as well.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from carbot.angles import wrap
from carbot.config import setting
from carbot.kinematics.geometry import Pose


@dataclass(frozen=True)
class BicycleConfig:
    wheelbase: float = setting(0.26, above=0.0, doc="distance between the axles (m)")
    rear_axle: float = setting(0.13, minimum=0.0, doc="distance from the body's centre back to the rear axle (m)")
    max_steering: float = setting(0.35, above=0.0, maximum=1.2, doc="steering limit (rad), either way")
    max_speed: float = setting(1.5, above=0.0, doc="speed at full throttle (m/s)")
    time_constant: float = setting(0.25, above=0.0, doc="first-order lag of the speed behind the throttle (s)")


class CarState(NamedTuple):
    x: float
    y: float
    yaw: float
    speed: float

    @property
    def pose(self) -> Pose:
        return Pose(self.x, self.y, self.yaw)


class Bicycle:
    def __init__(self, config: BicycleConfig | None = None):
        self.config = config or BicycleConfig()

    def clamp(self, steering: float) -> float:
        limit = self.config.max_steering
        return min(max(float(steering), -limit), limit)

    def turning_radius(self, steering: float) -> float:
        """Radius of the rear axle's circle (m), signed (positive turns left); inf when straight."""
        steering = self.clamp(steering)
        return math.inf if steering == 0 else self.config.wheelbase / math.tan(steering)

    def tightest_circle(self) -> float:
        """Radius (m) of the circle the body's centre drives at full lock (the rear axle's is smaller)."""
        return math.hypot(self.turning_radius(self.config.max_steering), self.config.rear_axle)

    def step(self, state: CarState, steering: float, speed: float, dt: float) -> CarState:
        """Drive `dt` seconds at a constant `speed` (m/s, negative reverses) and steering (rad, clamped)."""
        pose = self.advance(state.pose, steering, speed * dt)
        return CarState(pose.x, pose.y, pose.yaw, float(speed))

    def drive(self, state: CarState, steering: float, throttle: float, dt: float) -> CarState:
        """Drive `dt` seconds with a constant throttle in [-1, 1] (clamped): the speed lags behind it."""
        cfg = self.config
        target = min(max(float(throttle), -1.0), 1.0) * cfg.max_speed
        decay = math.exp(-dt / cfg.time_constant)
        speed = target + (state.speed - target) * decay
        distance = target * dt + (state.speed - target) * cfg.time_constant * (1.0 - decay)
        pose = self.advance(state.pose, steering, distance)
        return CarState(pose.x, pose.y, pose.yaw, speed)

    def advance(self, pose: Pose, steering: float, distance: float) -> Pose:
        """The body's pose after its rear axle has travelled `distance` (m) along its arc."""
        x, y, yaw = self.along(pose, steering, np.array([float(distance)]))[0]
        return Pose(float(x), float(y), float(yaw))

    def along(self, pose: Pose, steering: float, distances: np.ndarray) -> np.ndarray:
        """The body's poses (x, y, yaw; N x 3) after its rear axle has travelled each of `distances`
        (m) along one arc."""
        return self.along_arcs(pose, [steering], np.asarray(distances, dtype=float)[None])[0]

    def along_arcs(self, pose: Pose, steerings, distances: np.ndarray) -> np.ndarray:
        """The body's poses (x, y, yaw; S x N x 3) along S arcs from `pose`, arc k at steerings[k]
        after its rear axle has travelled each of distances[k] (S x N, or N for every arc): all at
        once, to the last bit as `along` one by one."""
        cfg = self.config
        distances = np.asarray(distances, dtype=float)
        curvature = np.array([math.tan(self.clamp(steering)) / cfg.wheelbase for steering in steerings])
        turn = distances * curvature[:, None]
        # Rear-axle displacement in its own frame: (R sin a, R (1 - cos a)), written
        # with sinc so that it stays exact and finite as the turn goes to zero.
        forward = distances * np.sinc(turn / math.pi)
        left = distances * (turn / 2) * np.sinc(turn / (2 * math.pi)) ** 2
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        rear_x = pose.x - cfg.rear_axle * c + forward * c - left * s
        rear_y = pose.y - cfg.rear_axle * s + forward * s + left * c
        yaw = pose.yaw + turn
        return np.stack([rear_x + cfg.rear_axle * np.cos(yaw), rear_y + cfg.rear_axle * np.sin(yaw), wrap(yaw)],
                        axis=-1)
