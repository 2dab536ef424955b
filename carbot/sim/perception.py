"""Perception measured on random scenes: the figures issue 4 asks for.

Each scan is one random scene (`carbot.world.generate.random_scene(seed)`),
seen by its car "me" through the A1M8 model with its noise, and compared with
the ground truth:
- heading error, over the scans whose status is ok; how often the status
  is ok although the column is completely hidden (it must never be), and how
  often it is ok when at least half the column is visible (availability);
- recall: of the cars within `RECALL_RANGE` and at least half visible, the
  share reported within `MATCH_DISTANCE` of their true centre (scans with
  status ok);
- ghosts: the share of ok scans reporting a neighbour with no car of the
  scene (visible or not) within `MATCH_DISTANCE`; each ghost is listed among
  the failures with the scene's object nearest to it (what it was made of);
- centre error: distance from each recalled car's true centre to its report;
- the daemon's fallback on the `no_column` scans, `by_corners=True`: how
  many it answers and its largest heading error (over 45°: a wrong corner).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from carbot.angles import wrap
from carbot.kinematics.geometry import edges, rectangle
from carbot.perception import PerceptionConfig, perceive
from carbot.world import A1M8, GroundTruth, RawScan, Scene, ground_truth
from carbot.world.generate import SENSING_CAR, random_scene

RECALL_RANGE = 6.0   # m
MATCH_DISTANCE = 0.3  # m
WRONG_HEADING_DEG = 5.0  # a heading further off than this is a wrong one (a wrong corner is 90 or 180 off)


@dataclass
class Figures:
    scans: int = 0
    statuses: Counter = field(default_factory=Counter)
    heading_errors: list = field(default_factory=list)   # degrees, ok scans
    hidden: int = 0                                      # scans with the column completely hidden
    column_seen: int = 0                                 # scans with at least half the column visible
    ok_when_seen: int = 0                                # ... whose status is ok
    ok_while_hidden: int = 0
    expected: int = 0                                    # cars perception must find
    found: int = 0
    ghost_scans: int = 0
    centre_errors: list = field(default_factory=list)    # m, found cars
    corner_errors: list = field(default_factory=list)    # degrees, no_column scans that by_corners answers
    failures: list = field(default_factory=list)         # (seed, what) for a look at the bad cases

    @property
    def ok_scans(self) -> int:
        return self.statuses["ok"]

    def summary(self) -> dict:
        h = np.array(self.heading_errors)
        c = np.array(self.centre_errors)
        return {
            "scans": self.scans,
            "statuses": dict(self.statuses),
            "heading_median_deg": float(np.median(h)) if len(h) else None,
            "heading_p99_deg": float(np.percentile(h, 99)) if len(h) else None,
            "heading_max_deg": float(h.max()) if len(h) else None,
            "wrong_heading_rate": float(np.mean(h > WRONG_HEADING_DEG)) if len(h) else None,
            "column_hidden_scans": self.hidden,
            "ok_rate_column_half_visible": self.ok_when_seen / self.column_seen if self.column_seen else None,
            "ok_while_column_hidden": self.ok_while_hidden,
            "recall": self.found / self.expected if self.expected else None,
            "expected_neighbours": self.expected,
            "ghost_scan_rate": self.ghost_scans / self.ok_scans if self.ok_scans else None,
            "centre_error_median_m": float(np.median(c)) if len(c) else None,
            "centre_error_p90_m": float(np.percentile(c, 90)) if len(c) else None,
            "by_corners_answers": len(self.corner_errors),
            "by_corners_max_deg": max(self.corner_errors, default=None),
        }


def evaluate(scans: int, first_seed: int = 0, config: PerceptionConfig | None = None,
             sensor: A1M8 | None = None, corners: bool = False) -> Figures:
    """Perception on `scans` random scenes, seeds first_seed, first_seed + 1, ...; `corners`: with
    furniture in the corners (`random_scene`)."""
    sensor = sensor or A1M8()
    figures = Figures()
    for seed in range(first_seed, first_seed + scans):
        scene, scan = seen_scene(seed, sensor, corners)
        angle, distance = sensor.config.body_frame(scan.angle_deg, scan.distance_mm)
        result = perceive(angle, distance, scan.quality, config)
        truth = ground_truth(scene, SENSING_CAR)
        _score(figures, seed, result, truth, scene)
        if result.status == "no_column":  # the daemon's fallback with no heading to go on
            by_corners = perceive(angle, distance, scan.quality, config, by_corners=True)
            if by_corners.ok:
                figures.corner_errors.append(float(abs(np.degrees(wrap(by_corners.heading - truth.heading)))))
    return figures


def seen_scene(seed: int, sensor: A1M8, corners: bool = False) -> tuple[Scene, RawScan]:
    """The random scene of `seed` and its sensing car's scan of it, with noise drawn from the seed."""
    scene = random_scene(seed, corners)
    return scene, sensor.revolution(scene, SENSING_CAR, np.random.default_rng(seed))


def ghosts_among(neighbours, truth: GroundTruth) -> np.ndarray:
    """Which of the reported neighbours are ghosts: no car of the scene within MATCH_DISTANCE."""
    reported = np.array([[n.x, n.y] for n in neighbours]).reshape(-1, 2)
    cars = np.array(list(truth.neighbours.values())).reshape(-1, 2)
    if len(cars) == 0:
        return np.ones(len(reported), dtype=bool)
    return np.hypot(*(reported[:, None] - cars[None]).transpose(2, 0, 1)).min(axis=1) > MATCH_DISTANCE


def _score(figures: Figures, seed: int, result, truth, scene) -> None:
    figures.scans += 1
    figures.statuses[result.status] += 1
    hidden = truth.column_visible == 0.0
    figures.hidden += hidden
    figures.column_seen += truth.column_visible >= 0.5
    if not result.ok:
        return
    figures.ok_when_seen += truth.column_visible >= 0.5
    figures.ok_while_hidden += hidden
    if hidden:
        figures.failures.append((seed, "ok although the column is hidden"))
    error = abs(np.degrees(wrap(result.heading - truth.heading)))
    figures.heading_errors.append(error)
    if error > 3:
        figures.failures.append((seed, f"heading off by {error:.1f}°"))

    reported = np.array([[n.x, n.y] for n in result.neighbours]).reshape(-1, 2)
    ghost = ghosts_among(result.neighbours, truth)
    figures.ghost_scans += bool(ghost.any())
    for neighbour in (n for n, is_ghost in zip(result.neighbours, ghost) if is_ghost):
        made_of = _nearest_object(scene, truth.position + (neighbour.x, neighbour.y))
        figures.failures.append((seed, f"ghost at {neighbour.range:.1f} m, {neighbour.points} returns: {made_of}"))

    taken = np.zeros(len(reported), dtype=bool)
    for name in truth.visible_neighbours(0.5):
        where = truth.neighbours[name]
        if np.hypot(*where) > RECALL_RANGE:
            continue
        figures.expected += 1
        gaps = np.hypot(*(reported - where).T) if len(reported) else np.empty(0)
        gaps = np.where(taken, np.inf, gaps)
        if len(gaps) and gaps.min() <= MATCH_DISTANCE:
            taken[np.argmin(gaps)] = True
            figures.found += 1
            figures.centre_errors.append(float(gaps.min()))
        else:
            figures.failures.append((seed, f"missed {name} at {np.hypot(*where):.1f} m, "
                                           f"{truth.visible[name]:.0%} visible"))


def _nearest_object(scene, point: np.ndarray) -> str:
    """What a ghost was made of, for a look at the failures: the scene's object nearest to it."""
    config = scene.config
    found = [(_to_outline(point, rectangle(b.centre, b.size[0], b.size[1], b.yaw)),
              f"box {i} ({b.size[0]:.2f} x {b.size[1]:.2f} m)") for i, b in enumerate(config.boxes)]
    found += [(float(np.hypot(*(point - p.centre))) - p.radius, f"post {i} (radius {p.radius:.3f} m)")
              for i, p in enumerate(config.posts)]
    found += [(float(np.hypot(*(chair.leg_centres() - point).T).min()), f"chair {i}")
              for i, chair in enumerate(config.chairs)]
    found += [(_to_outline(point, scene.outline(name)), f"car {name}") for name in scene.car_names
              if name != SENSING_CAR]
    found += [(_to_outline(point, scene.room), "a wall"), (_to_outline(point, scene.column), "the column")]
    distance, what = min(found)
    return f"{max(distance, 0.0):.2f} m from {what}"


def _to_outline(point: np.ndarray, polygon: np.ndarray) -> float:
    """Distance from a point to a polygon's sides."""
    starts, vectors = edges(polygon)
    along = np.clip(np.einsum("ij,ij->i", point - starts, vectors) / np.einsum("ij,ij->i", vectors, vectors), 0, 1)
    return float(np.hypot(*(point - starts - along[:, None] * vectors).T).min())
