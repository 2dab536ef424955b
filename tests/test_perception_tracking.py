"""HeadingTracker: a heading that jumps is rejected until scans agree on it."""

import math

import numpy as np

from carbot.angles import wrap
from carbot.perception import HeadingTracker, Perception, perceive


def ok(heading):
    return Perception("ok", heading=heading)


def test_a_steady_heading_passes_and_a_jump_is_rejected():
    tracker = HeadingTracker()
    assert tracker.update(ok(0.30)).ok
    assert tracker.update(ok(0.31)).ok
    jumped = tracker.update(ok(0.31 + math.pi / 2))  # another corner taken for the column
    assert jumped.status == "heading_jump" and jumped.heading is None
    assert tracker.update(ok(0.32)).ok and tracker.heading == 0.32


def test_the_car_turning_is_no_jump():
    tracker = HeadingTracker()
    tracker.update(ok(3.0))
    assert tracker.update(ok(3.0 + 0.5 - 2 * math.pi), turned=0.5).ok  # across the wrap too


def test_a_new_heading_is_believed_once_scans_agree_on_it():
    tracker = HeadingTracker(confirm=3)
    tracker.update(ok(0.0))
    assert [tracker.update(ok(2.0)).status for _ in range(3)] == ["heading_jump", "heading_jump", "ok"]
    assert tracker.heading == 2.0


def test_other_statuses_pass_through_and_keep_the_heading():
    tracker = HeadingTracker()
    tracker.update(ok(1.0))
    assert tracker.update(Perception("no_column")).status == "no_column"
    assert tracker.update(ok(1.05)).ok


def _scans(scene, car, count):
    from carbot.world import A1M8

    sensor = A1M8()
    for seed in range(count):
        raw = sensor.revolution(scene, car, np.random.default_rng(seed))
        angle, distance = sensor.config.body_frame(raw.angle_deg, raw.distance_mm)
        yield angle, distance, raw.quality


def test_over_scans_a_look_alike_in_another_corner_is_never_believed():
    # The column hidden behind a crate, a bin where it would stand in the south-west corner: scan after
    # scan the tracker hears of one candidate, the bin, and never takes its heading.
    from carbot.world import Scene

    scene = Scene.from_dict({"room": {"size": [6.0, 5.0]}, "cars": [{"name": "a", "pose": [2.6, 2.2, 0.3]}],
                             "boxes": [{"centre": [4.6, 3.8], "size": [0.8, 0.2], "yaw": -0.8}],
                             "posts": [{"centre": [0.5, 0.5], "radius": 0.15}]})
    tracker = HeadingTracker()
    for scan in _scans(scene, "a", 60):
        result = tracker.update(perceive(*scan, heading_hint=tracker.heading, by_corners=tracker.heading is None))
        assert tracker.heading is None or abs(wrap(tracker.heading - 0.3)) < 0.05
        assert not result.ok or abs(wrap(result.heading - 0.3)) < 0.05


def test_over_scans_the_column_far_away_is_told_from_a_look_alike_by_its_exact_fit():
    # Cars hide two corners; a box 0.36 m square stands 0.55 m from the south and west walls. One
    # scan at 4 m cannot tell north; the column's fit over scans is exact, the box's is not.
    from carbot.world import Scene

    scene = Scene.from_dict({"room": {"size": [6.0, 5.0]},
                             "cars": [{"name": "a", "pose": [2.2, 1.6, 0.3]}, {"name": "b", "pose": [1.2, 2.6, 1.2]},
                                      {"name": "c", "pose": [3.6, 0.9, 0.2]}],
                             "boxes": [{"centre": [0.55, 0.55], "size": [0.36, 0.36]}]})
    tracker = HeadingTracker()
    statuses = []
    for scan in _scans(scene, "a", 150):
        result = tracker.update(perceive(*scan, heading_hint=tracker.heading, by_corners=tracker.heading is None))
        statuses.append(result.status)
        assert tracker.heading is None or abs(wrap(tracker.heading - 0.3)) < 0.05
    assert tracker.heading is not None and statuses[-1] == "ok"
