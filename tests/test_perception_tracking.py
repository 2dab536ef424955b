"""HeadingTracker: a heading that jumps is rejected until scans agree on it."""

import math

from carbot.perception import HeadingTracker, Perception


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
