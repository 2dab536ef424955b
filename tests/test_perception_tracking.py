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
    assert [tracker.update(ok(0.5)).status for _ in range(3)] == ["heading_jump", "heading_jump", "ok"]
    assert tracker.heading == 0.5


def test_a_heading_in_another_corner_is_believed_only_on_exact_fits_of_the_column():
    # A look-alike in another corner (a quarter or half turn off) fits the column closely but not
    # exactly; with scans that tell nothing between, it once turned a car half a turn.
    tracker = HeadingTracker(confirm=3)
    tracker.update(ok(0.0))
    look_alike = Perception("ok", heading=math.pi, column_seen=True, column_exact=False)
    for _ in range(6):
        assert tracker.update(look_alike).status == "heading_jump"
        assert tracker.update(Perception("no_column")).status == "no_column"
    assert tracker.heading == 0.0
    column = Perception("ok", heading=math.pi / 2, column_seen=True, column_exact=True)
    assert [tracker.update(column).status for _ in range(3)] == ["heading_jump", "heading_jump", "ok"]
    assert tracker.heading == math.pi / 2


def test_other_statuses_pass_through_and_keep_the_heading():
    tracker = HeadingTracker()
    tracker.update(ok(1.0))
    assert tracker.update(Perception("no_column")).status == "no_column"
    assert tracker.update(ok(1.05)).ok


def test_the_column_agrees_from_a_scan_that_sees_it_until_one_sees_past_its_place():
    tracker = HeadingTracker()
    tracker.update(Perception("ok", heading=1.0, column_seen=False))  # a first heading from the corners
    assert not tracker.agrees
    tracker.update(Perception("ok", heading=1.01, column_seen=True))
    assert tracker.agrees
    tracker.update(Perception("ok", heading=1.02, column_seen=False))  # hidden: nothing against it
    assert tracker.agrees
    tracker.update(Perception("no_column"))  # with the heading as hint: the column's place seen past
    assert not tracker.agrees and tracker.heading is not None
    tracker.update(Perception("ok", heading=1.02, column_seen=False))
    assert not tracker.agrees
    tracker.update(Perception("ok", heading=1.0, column_seen=True))
    tracker.forget()
    assert not tracker.agrees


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


def test_a_wrong_corner_the_corners_alone_give_in_one_scan_is_never_believed():
    # Room 10 x 8 m, a door in the west wall (its recess behind), a bin in the north-west corner, a
    # box in the south-west one; four cars about car c4, 6.8 m from the column, which shows in few
    # scans. About one scan in a hundred puts north a quarter turn off from the corners alone (the
    # column not seen); never two in a row. The tracker believes a heading from the corners alone only
    # once `confirm` scans in a row agree: it never believes that one.
    from carbot.world import Scene

    cars = {"c0": [6.159, 5.488, 0.165], "c1": [4.639, 4.582, -0.585], "c2": [5.206, 5.05, 3.124],
            "c3": [4.077, 5.157, -0.069], "c4": [3.968, 3.556, 1.217]}
    scene = Scene.from_dict({"room": {"size": [10.0, 8.0]},
                             "cars": [{"name": name, "pose": pose} for name, pose in cars.items()],
                             "doors": [{"wall": "west", "at": 0.818, "width": 0.977, "depth": 1.298}],
                             "posts": [{"centre": [0.462, 7.61], "radius": 0.151}],
                             "boxes": [{"centre": [5.101, 0.273], "size": [1.685, 0.467]},
                                       {"centre": [0.335, 0.396], "size": [0.238, 0.238]}]})
    tracker = HeadingTracker()
    wrong_scans = 0
    for scan in _scans(scene, "c4", 300):
        seen = perceive(*scan, heading_hint=tracker.heading, by_corners=tracker.heading is None)
        wrong_scans += seen.ok and abs(wrap(seen.heading - 1.217)) > 0.1
        tracker.update(seen)
        assert tracker.heading is None or abs(wrap(tracker.heading - 1.217)) < 0.05
    assert wrong_scans  # the case: single scans that would have been believed


def test_worth_a_look_is_the_corner_whose_object_fits_the_column_not_one_measured_off():
    # Far away neither fit is exact: the tracker cannot believe either, but one corner's object is
    # measured where the column stands (within its noise) and the other's 10 cm off.
    from carbot.perception.result import ColumnCandidate

    tracker = HeadingTracker(confirm=3)
    column, bin_ = ColumnCandidate(0.4, (0.01, -0.01), (400.0, 400.0)), ColumnCandidate(0.4 + math.pi, (0.10, 0.08),
                                                                                         (400.0, 400.0))
    looks = []
    for _ in range(5):
        tracker.update(Perception("walls_ambiguous", candidates=(bin_, column),
                                  quarters=tuple((0.4 + k * math.pi / 2, True) for k in range(4))))
        looks.append(tracker.worth_a_look())
    assert tracker.heading is None
    assert looks[:2] == [None, None] and looks[2:] == [0.4] * 3  # measured in `confirm` scans first
    tracker.update(ok(0.4))
    assert tracker.worth_a_look() is None  # north known: nothing to look at


def test_a_first_heading_from_the_corners_alone_is_believed_at_once_unless_another_corner_fits():
    from carbot.perception.result import ColumnCandidate

    hidden = Perception("ok", heading=0.4, column_seen=False)  # the column behind a car, the other corners empty
    tracker = HeadingTracker(confirm=3)
    assert tracker.update(hidden).ok and tracker.heading == 0.4
    # A bin in another corner has fitted the column (far away, not exactly): the corners alone must
    # agree scan after scan.
    tracker = HeadingTracker(confirm=3)
    bin_ = ColumnCandidate(0.4 + math.pi / 2, (0.01, 0.0), (400.0, 400.0))
    tracker.update(Perception("walls_ambiguous", candidates=(bin_,), quarters=((0.4 + math.pi / 2, True),)))
    assert [tracker.update(hidden).status for _ in range(3)] == ["no_column", "no_column", "ok"]
    assert tracker.heading == 0.4


def test_a_forgotten_heading_is_told_again_over_scans():
    # The daemon stopped trusting the heading (driven blind, or the walls contradict it): ambiguous
    # scans are weighed again as at the start, where a tracker holding the old one let them pass.
    from carbot.perception.result import ColumnCandidate

    tracker = HeadingTracker(confirm=3)
    tracker.update(ok(1.0))
    tracker.forget()
    column = ColumnCandidate(0.4, (0.0, 0.0), (400.0, 400.0))
    for _ in range(3):
        tracker.update(Perception("walls_ambiguous", candidates=(column,), quarters=((0.4, True),)))
    assert tracker.heading is None and tracker.worth_a_look() == 0.4


def test_after_a_heading_is_dropped_the_corners_alone_must_agree_scan_after_scan():
    # Turned by hand, the column hidden: the daemon drops the heading; one scan's corners alone may be
    # a wall's misfit off, so a new heading from them as far off as a jump is believed only once
    # `confirm` scans agree.
    tracker = HeadingTracker(confirm=3)
    tracker.update(ok(1.0))
    tracker.forget()
    hidden = Perception("ok", heading=1.25, column_seen=False)
    assert [tracker.update(hidden).status for _ in range(3)] == ["no_column", "no_column", "ok"]
    assert tracker.heading == 1.25
    # Dropped for having been driven blind too long, and the corners agree with it: believed at once.
    tracker.forget()
    assert tracker.update(Perception("ok", heading=1.3, column_seen=False)).ok and tracker.heading == 1.3


def test_after_a_heading_is_dropped_a_column_seen_in_another_corner_is_believed_only_on_an_exact_fit():
    # The walls put the tracked heading off theirs (odometry): it is dropped, off by degrees. A bin in
    # another corner then passes for the column, its fit loose (wedge7 furnished, seed 0: one face 12 cm
    # off at 5.5 m), scan after scan: never believed. The column seen in the dropped heading's corner is,
    # and so is an exact fit anywhere (a car carried round, its heading a quarter turn off).
    tracker = HeadingTracker(confirm=3)
    tracker.update(ok(1.0))
    tracker.forget()
    look_alike = Perception("ok", heading=1.0 - math.pi / 2 + 0.02, column_seen=True)
    assert [tracker.update(look_alike).status for _ in range(5)] == ["no_column"] * 5
    assert tracker.heading is None
    seen_there = Perception("ok", heading=1.12, column_seen=True)
    assert tracker.update(seen_there).ok and tracker.heading == 1.12
    tracker.forget()
    exact = Perception("ok", heading=1.0 + math.pi / 2, column_seen=True, column_exact=True)
    assert tracker.update(exact).ok and tracker.heading == exact.heading
