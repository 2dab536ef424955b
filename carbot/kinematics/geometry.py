"""Plane geometry of the simulated room: poses, rectangles, polygons.

Everything here is in the global frame (x east, y north, metres, angles
counter-clockwise from east), as docs/design.md §1 fixes.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Pose(NamedTuple):
    """Where a body is and which way its x axis points (yaw, radians CCW from east)."""

    x: float
    y: float
    yaw: float


# The corners of a 1 x 1 square about its centre, counter-clockwise from front left: every outline's.
UNIT_SQUARE = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=float) / 2


def in_frames(poses: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points given in a pose's own frame (M x 2: x along its yaw), for each pose (x, y, yaw), in the
    frame the poses are in: poses x M x 2."""
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    c, s = np.cos(poses[:, 2:3]), np.sin(poses[:, 2:3])
    u, v = points[:, 0], points[:, 1]
    return np.stack([poses[:, :1] + c * u - s * v, poses[:, 1:2] + s * u + c * v], axis=-1)


def outlines(poses: np.ndarray, length: float, width: float) -> np.ndarray:
    """The 4 corners of a length x width rectangle at each pose (x, y, yaw), `length` along yaw:
    poses x 4 x 2, counter-clockwise."""
    return in_frames(poses, UNIT_SQUARE * (length, width))


def rectangle(centre: tuple[float, float], length: float, width: float, yaw: float) -> np.ndarray:
    """The 4 corners (4 x 2) of one rectangle, counter-clockwise; `length` lies along `yaw` (the
    world's solids: a rotation matrix, as the scenes have always been drawn to the last bit)."""
    c, s = np.cos(yaw), np.sin(yaw)
    rotation = np.array([[c, -s], [s, c]])
    return (UNIT_SQUARE * (length, width)) @ rotation.T + np.asarray(centre, dtype=float)


def edges(polygon: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The closed polygon's sides as (starts, vectors), each (n x 2)."""
    starts = np.asarray(polygon, dtype=float)
    return starts, np.roll(starts, -1, axis=0) - starts


def signed_area(polygon: np.ndarray) -> float:
    """Positive for counter-clockwise vertices (shoelace formula)."""
    x, y = np.asarray(polygon, dtype=float).T
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def is_simple(polygon: np.ndarray) -> bool:
    """True if no two non-adjacent sides touch and the area is not zero."""
    starts, vectors = edges(polygon)
    n = len(starts)
    if n < 3 or abs(signed_area(polygon)) < 1e-12:
        return False
    for i in range(n):
        for j in range(i + 1, n):
            if j == i + 1 or (i == 0 and j == n - 1):
                continue  # adjacent sides share a vertex by construction
            if _segments_touch(starts[i], vectors[i], starts[j], vectors[j]):
                return False
    return True


def _segments_touch(p: np.ndarray, r: np.ndarray, q: np.ndarray, s: np.ndarray) -> bool:
    denom = _cross(r, s)
    qp = q - p
    if abs(denom) < 1e-12:  # parallel: they touch only if collinear and overlapping
        if abs(_cross(qp, r)) > 1e-12:
            return False
        rr = float(np.dot(r, r))
        t0, t1 = sorted((np.dot(qp, r) / rr, np.dot(qp + s, r) / rr))
        return t1 >= 0.0 and t0 <= 1.0
    t = _cross(qp, s) / denom
    u = _cross(qp, r) / denom
    return 0.0 <= t <= 1.0 and 0.0 <= u <= 1.0


def _cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def contains(polygon: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Which points (k x 2) lie strictly inside the simple polygon (even-odd rule)."""
    points = np.atleast_2d(np.asarray(points, dtype=float))
    starts, vectors = edges(polygon)
    ends = starts + vectors
    px, py = points[:, 0:1], points[:, 1:2]
    straddles = (starts[:, 1] > py) != (ends[:, 1] > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = starts[:, 0] + (py - starts[:, 1]) * vectors[:, 0] / vectors[:, 1]
    return np.count_nonzero(straddles & (px < x_cross), axis=1) % 2 == 1


def convex_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """True if two convex polygons overlap (separating axis theorem); touching counts as apart."""
    for polygon in (a, b):
        _, vectors = edges(polygon)
        for axis in np.column_stack([-vectors[:, 1], vectors[:, 0]]):
            pa, pb = a @ axis, b @ axis
            if pa.max() <= pb.min() + 1e-12 or pb.max() <= pa.min() + 1e-12:
                return False
    return True


def point_segment_distances(points: np.ndarray, starts: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """Distance from each of k points to each of m segments (start + t * vector, 0 <= t <= 1): k x m."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    px, py = points[:, 0:1] - starts[:, 0], points[:, 1:2] - starts[:, 1]
    vx, vy = vectors[:, 0], vectors[:, 1]
    lengths = vx * vx + vy * vy
    t = np.clip((px * vx + py * vy) / np.where(lengths > 0, lengths, 1.0), 0.0, 1.0)  # a point-like segment: t = 0
    return np.hypot(px - t * vx, py - t * vy)


def segment_distances(starts_a: np.ndarray, vectors_a: np.ndarray,
                      starts_b: np.ndarray, vectors_b: np.ndarray) -> np.ndarray:
    """Least distance between each of n segments and each of m others: n x m, 0 where they cross or touch."""
    ends_a, ends_b = starts_a + vectors_a, starts_b + vectors_b
    # Apart segments are nearest at an endpoint of one of them.
    nearest = np.minimum(
        np.minimum(point_segment_distances(starts_a, starts_b, vectors_b),
                   point_segment_distances(ends_a, starts_b, vectors_b)),
        np.minimum(point_segment_distances(starts_b, starts_a, vectors_a),
                   point_segment_distances(ends_b, starts_a, vectors_a)).T)
    # A proper crossing: each segment's ends lie strictly on opposite sides of the other.
    crossing = ((line_sides(starts_b, vectors_b, starts_a) * line_sides(starts_b, vectors_b, ends_a) < 0)
                & (line_sides(starts_a, vectors_a, starts_b).T * line_sides(starts_a, vectors_a, ends_b).T < 0))
    return np.where(crossing, 0.0, nearest)


def line_sides(starts: np.ndarray, vectors: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Which side of each of m lines each of k points lies (k x m): > 0 left, < 0 right, 0 on it."""
    px, py = points[:, 0:1] - starts[:, 0], points[:, 1:2] - starts[:, 1]
    return vectors[:, 0] * py - vectors[:, 1] * px
