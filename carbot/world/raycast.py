"""Vectorised ray casting against line segments and circles.

All rays of a scan are cast at once: every ray against every segment and
circle as one (rays x obstacles) numpy array, so the cost is a few array
operations per scan, not a Python loop per ray.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Obstacles:
    """What rays can hit: segments (start + t * vector, 0 <= t <= 1) and circles."""

    starts: np.ndarray    # m x 2
    vectors: np.ndarray   # m x 2
    centres: np.ndarray   # k x 2
    radii: np.ndarray     # k

    @staticmethod
    def empty() -> Obstacles:
        return Obstacles(np.empty((0, 2)), np.empty((0, 2)), np.empty((0, 2)), np.empty(0))

    def __add__(self, other: Obstacles) -> Obstacles:
        return Obstacles(np.vstack([self.starts, other.starts]), np.vstack([self.vectors, other.vectors]),
                         np.vstack([self.centres, other.centres]), np.concatenate([self.radii, other.radii]))


def cast(origin: tuple[float, float], angles: np.ndarray, obstacles: Obstacles) -> np.ndarray:
    """Distance (m) along each ray from `origin` at global `angles` (rad) to the nearest hit; inf if none.

    A ray starting inside a circle, or exactly on a segment, does not hit it
    there: only hits at a distance > 0 count, so the sensor's own position never
    blocks its view.
    """
    angles = np.asarray(angles, dtype=float)
    ox, oy = float(origin[0]), float(origin[1])
    ux, uy = np.cos(angles)[:, None], np.sin(angles)[:, None]
    return np.minimum(_segment_hits(ox, oy, ux, uy, obstacles), _circle_hits(ox, oy, ux, uy, obstacles))


def _segment_hits(ox: float, oy: float, ux: np.ndarray, uy: np.ndarray, obstacles: Obstacles) -> np.ndarray:
    if len(obstacles.starts) == 0:
        return np.full(ux.shape[0], np.inf)
    px, py = obstacles.starts[:, 0] - ox, obstacles.starts[:, 1] - oy
    dx, dy = obstacles.vectors[:, 0], obstacles.vectors[:, 1]
    # origin + t u = start + s d  ->  t = (p x d) / (u x d),  s = (p x u) / (u x d)
    denom = ux * dy - uy * dx
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # parallel: denom ~ 0
        t = (px * dy - py * dx) / denom
        s = (px * uy - py * ux) / denom
    hit = (denom != 0) & (t > 0) & (s >= 0) & (s <= 1)
    return np.where(hit, t, np.inf).min(axis=1)


def _circle_hits(ox: float, oy: float, ux: np.ndarray, uy: np.ndarray, obstacles: Obstacles) -> np.ndarray:
    if len(obstacles.centres) == 0:
        return np.full(ux.shape[0], np.inf)
    cx, cy = obstacles.centres[:, 0] - ox, obstacles.centres[:, 1] - oy
    # |t u - c|^2 = r^2 with |u| = 1  ->  t = b -+ sqrt(b^2 - (|c|^2 - r^2)),  b = u . c
    b = ux * cx + uy * cy
    disc = b * b - (cx * cx + cy * cy - obstacles.radii ** 2)
    root = np.sqrt(np.maximum(disc, 0.0))
    near = b - root
    outside = near > 0  # from inside a circle the ray leaves it: no hit
    return np.where((disc >= 0) & outside, near, np.inf).min(axis=1)
