"""The memory of other cars: hidden ones are kept, ones that left are dropped, and never more than there are."""

import math

import numpy as np

from carbot.perception import Neighbour, Perception, Wall
from carbot.planner.neighbours import KEEP_S, NeighbourMemory, moving

ANGLES = np.radians(np.arange(360.0))  # body frame; heading 0, so also the global frame
FAR = 5.0  # m: the wall behind everything


def _car(x: float, y: float, yaw: float = 0.0) -> Neighbour:
    return Neighbour(x, y, math.hypot(x, y), math.atan2(y, x), yaw, 20)


def _scan(*blocks: tuple[float, float]) -> np.ndarray:
    """Distances: the wall at FAR, and a return at `range` on each (bearing, range) block (a 10° wide thing)."""
    distance = np.full(len(ANGLES), FAR)
    for bearing, at in blocks:
        near = np.abs((ANGLES - bearing + math.pi) % (2 * math.pi) - math.pi) <= math.radians(5)
        distance[near] = at
    return distance


def _seen(*cars: Neighbour, column=None, walls=()) -> Perception:
    return Perception("ok", 0.0, column, cars, walls)


def _positions(seen: Perception) -> set[tuple[float, float]]:
    return {(round(n.x, 3), round(n.y, 3)) for n in seen.neighbours}


def test_a_car_hidden_behind_a_nearer_one_is_kept():
    memory = NeighbourMemory(others=2)
    memory.update(_seen(_car(1.0, 0.0), _car(3.0, 0.0)), ANGLES, _scan((0.0, 1.0)), now=0.0)
    # The far car is now behind the near one: only the near one is detected.
    later = memory.update(_seen(_car(1.0, 0.0)), ANGLES, _scan((0.0, 1.0)), now=1.0)
    assert _positions(later) == {(1.0, 0.0), (3.0, 0.0)}


def test_a_car_hidden_for_longer_than_the_keep_time_is_let_go():
    # It may have stepped on behind the one that hides it: after KEEP_S only the car seen is planned with.
    memory = NeighbourMemory(others=2)
    memory.update(_seen(_car(1.0, 0.0), _car(3.0, 0.0)), ANGLES, _scan((0.0, 1.0)), now=0.0)
    kept = memory.update(_seen(_car(1.0, 0.0)), ANGLES, _scan((0.0, 1.0)), now=KEEP_S - 1.0)
    assert _positions(kept) == {(1.0, 0.0), (3.0, 0.0)}
    gone = memory.update(_seen(_car(1.0, 0.0)), ANGLES, _scan((0.0, 1.0)), now=KEEP_S + 1.0)
    assert _positions(gone) == {(1.0, 0.0)}


def test_a_car_whose_place_the_scan_sees_through_is_dropped():
    memory = NeighbourMemory(others=1)
    memory.update(_seen(_car(0.0, 2.0)), ANGLES, _scan((math.pi / 2, 2.0)), now=0.0)
    gone = memory.update(_seen(), ANGLES, _scan(), now=1.0)  # the wall at 5 m where it stood
    assert gone.neighbours == ()


def test_a_remembered_car_that_would_stand_in_a_wall_or_the_column_is_dropped():
    # A car 3 m east, hidden behind one 1 m east. The east wall is found 3.1 m east: the hidden car
    # fits there along the wall (0.15 m half-width), not across it (0.225 m half-length). Its
    # position is odometry's, which drifts; the returns hiding it are no proof it is there.
    hidden = _scan((0.0, 1.0))
    near_wall = (Wall("east", 3.1, 40),)
    for yaw, kept in ((math.pi / 2, True), (0.0, False)):
        memory = NeighbourMemory(others=2)
        memory.update(_seen(_car(1.0, 0.0), _car(3.0, 0.0, yaw)), ANGLES, hidden, now=0.0)
        later = memory.update(_seen(_car(1.0, 0.0), walls=near_wall), ANGLES, hidden, now=1.0)
        assert ((3.0, 0.0) in _positions(later)) is kept
    memory = NeighbourMemory(others=2)
    memory.update(_seen(_car(1.0, 0.0), _car(3.0, 0.0)), ANGLES, hidden, now=0.0)
    # The column found 0.22 m beside its centre: not under it, but 8 cm into its outline.
    later = memory.update(_seen(_car(1.0, 0.0), column=(3.0, 0.22)), ANGLES, hidden, now=1.0)
    assert _positions(later) == {(1.0, 0.0)}


def test_never_more_cars_than_there_are_the_ones_seen_now_first():
    # Two others. A car is remembered 3 m east, then hidden behind a near one. It drives off
    # unseen and turns up north: the old place is still hidden, but both others are seen now.
    memory = NeighbourMemory(others=2)
    memory.update(_seen(_car(1.0, 0.0), _car(3.0, 0.0)), ANGLES, _scan((0.0, 1.0)), now=0.0)
    later = memory.update(_seen(_car(1.0, 0.0), _car(0.0, 2.0)), ANGLES, _scan((0.0, 1.0), (math.pi / 2, 2.0)),
                          now=1.0)
    assert _positions(later) == {(1.0, 0.0), (0.0, 2.0)}


def test_with_more_remembered_than_missing_the_latest_seen_are_kept():
    memory = NeighbourMemory(others=2)
    hidden = _scan((0.0, 1.0), (math.pi, 1.0))  # two near things, east and west, hide whatever is behind
    memory.update(_seen(_car(1.0, 0.0), _car(3.0, 0.0)), ANGLES, hidden, now=0.0)
    memory.update(_seen(_car(1.0, 0.0), _car(-3.0, 0.0)), ANGLES, hidden, now=1.0)  # 3 m east hidden: kept
    later = memory.update(_seen(_car(1.0, 0.0)), ANGLES, hidden, now=2.0)  # both far ones hidden
    assert _positions(later) == {(1.0, 0.0), (-3.0, 0.0)}  # the one seen at 1 s, not the one from 0 s


def test_a_hidden_car_takes_its_slot_back_from_a_thing_not_known_to_be_a_car():
    # Two others, both seen (3 m east, and 1 m east: known cars). Then the far one is hidden behind
    # the near one, and a bin 2 m north, never seen to move (the room map kept it unconfirmed, one
    # slot being free), is fitted as a car: the hidden car keeps the slot.
    memory = NeighbourMemory(others=2)
    hidden = _scan((0.0, 1.0), (math.pi / 2, 2.0))
    memory.update(_seen(_car(1.0, 0.0), _car(3.0, 0.0)), ANGLES, hidden, now=0.0)
    bin_ = _car(0.0, 2.0)
    later = memory.update(_seen(_car(1.0, 0.0), bin_), ANGLES, hidden, now=1.0, unconfirmed=[bin_])
    assert _positions(later) == {(1.0, 0.0), (3.0, 0.0)} and memory.added == 1
    # Hidden past KEEP_S, it is let go, and the unconfirmed thing takes the free slot.
    gone = memory.update(_seen(_car(1.0, 0.0), bin_), ANGLES, hidden, now=KEEP_S + 1.0, unconfirmed=[bin_])
    assert _positions(gone) == {(1.0, 0.0), (0.0, 2.0)} and memory.added == 0


def test_a_car_once_known_stays_known_and_an_unconfirmed_thing_seen_comes_before_one_remembered():
    memory = NeighbourMemory(others=2)
    hidden = _scan((0.0, 1.0), (math.pi / 2, 2.0), (math.pi, 1.0))  # the far car behind the near one
    memory.update(_seen(_car(1.0, 0.0), _car(3.0, 0.0)), ANGLES, hidden, now=0.0)
    # Seen again, the far one only as unconfirmed (the room map's cells about it grazed since): it is
    # still a car, and hidden next, it keeps its slot from a bin seen now.
    far = _car(3.02, 0.0)
    memory.update(_seen(_car(1.0, 0.0), far), ANGLES, hidden, now=1.0, unconfirmed=[far])
    bin_ = _car(0.0, 2.0)
    later = memory.update(_seen(_car(1.0, 0.0), bin_), ANGLES, hidden, now=2.0, unconfirmed=[bin_])
    assert _positions(later) == {(1.0, 0.0), (3.02, 0.0)}
    # Two unconfirmed things for one slot: the one seen now, not the one remembered (still there).
    memory = NeighbourMemory(others=2)
    memory.update(_seen(_car(1.0, 0.0), bin_), ANGLES, hidden, now=0.0, unconfirmed=[bin_])
    box = _car(-3.0, 0.0)
    later = memory.update(_seen(_car(1.0, 0.0), box), ANGLES, hidden, now=1.0, unconfirmed=[box])
    assert _positions(later) == {(1.0, 0.0), (-3.0, 0.0)} and memory.added == 0


def test_a_thing_remembered_unconfirmed_is_not_brought_back_where_the_room_map_now_calls_it_furniture():
    # A bin 2 m north kept unconfirmed for a free slot (the room map could not yet tell the corner it
    # stands in); next scan the room map fits it again and leaves it out as furniture: its returns are
    # still there, and the memory would bring it back for good (furnished wedge, seed 0).
    memory = NeighbourMemory(others=2)
    scan = _scan((0.0, 1.0), (math.pi / 2, 2.0))
    bin_ = _car(0.0, 2.0)
    memory.update(_seen(_car(1.0, 0.0), bin_), ANGLES, scan, now=0.0, unconfirmed=[bin_])
    assert _positions(memory.update(_seen(_car(1.0, 0.0)), ANGLES, scan, now=1.0, unconfirmed=[])) == \
        {(1.0, 0.0), (0.0, 2.0)}  # left out of the scan's without a word: remembered, still there
    later = memory.update(_seen(_car(1.0, 0.0)), ANGLES, scan, now=2.0, unconfirmed=[], furniture=[_car(0.05, 2.02)])
    assert _positions(later) == {(1.0, 0.0)} and memory.added == 0


def test_what_a_scan_not_sorted_saw_is_not_known_to_be_a_car_for_it():
    # The room map sorts a scan only where it places the car (the column's place): a bin seen in one
    # it could not sort is not a car it knows, and seen again, then hidden, it does not keep a slot.
    memory = NeighbourMemory(others=2)
    hidden = _scan((0.0, 1.0), (math.pi / 2, 2.0), (math.pi, 1.0))
    bin_, box = _car(0.0, 2.0), _car(-3.0, 0.0)
    assert _positions(memory.update(_seen(_car(1.0, 0.0), bin_), ANGLES, hidden, now=0.0, unconfirmed=None)) == \
        {(1.0, 0.0), (0.0, 2.0)}  # not sorted: every one seen is kept
    memory.update(_seen(_car(1.0, 0.0), bin_), ANGLES, hidden, now=1.0, unconfirmed=[bin_])
    later = memory.update(_seen(_car(1.0, 0.0), box), ANGLES, hidden, now=2.0, unconfirmed=[box])
    assert _positions(later) == {(1.0, 0.0), (-3.0, 0.0)}


def test_the_cars_own_step_shifts_the_remembered_ones():
    memory = NeighbourMemory(others=2)
    memory.update(_seen(_car(1.0, 0.0), _car(3.0, 0.0)), ANGLES, _scan((0.0, 1.0)), now=0.0)
    memory.moved((0.5, 0.0))  # it drove half a metre east
    later = memory.update(_seen(_car(0.5, 0.0)), ANGLES, _scan((0.0, 0.5)), now=1.0)
    assert _positions(later) == {(0.5, 0.0), (2.5, 0.0)}


def test_the_column_corrects_where_the_cars_own_step_shifted_the_remembered_ones():
    # Planned half a metre east, the step ended 0.4 m east: the column, 4 m north-east, says so.
    memory = NeighbourMemory(others=2)
    memory.update(_seen(_car(1.0, 0.0), _car(3.0, 0.0), column=(4.0, 4.0)), ANGLES, _scan((0.0, 1.0)), now=0.0)
    memory.moved((0.5, 0.0))
    later = memory.update(_seen(_car(0.6, 0.0), column=(3.6, 4.0)), ANGLES, _scan((0.0, 0.6)), now=1.0)
    assert _positions(later) == {(0.6, 0.0), (2.6, 0.0)}


def test_a_step_that_went_far_off_its_plan_leaves_nothing_remembered():
    memory = NeighbourMemory(others=2)
    memory.update(_seen(_car(1.0, 0.0), _car(3.0, 0.0), column=(4.0, 4.0)), ANGLES, _scan((0.0, 1.0)), now=0.0)
    memory.moved((0.5, 0.0))  # the column says it did not move at all
    later = memory.update(_seen(_car(1.0, 0.0), column=(4.0, 4.0)), ANGLES, _scan((0.0, 1.0)), now=1.0)
    assert _positions(later) == {(1.0, 0.0)}


def test_a_car_that_shifted_between_two_scans_is_moving_one_that_stood_still_is_not():
    before = _seen(_car(1.0, 0.0), _car(0.0, 1.5))
    assert not moving(before, _seen(_car(1.005, 0.0), _car(0.0, 1.5)), within=2.0)  # perception's scatter
    assert moving(before, _seen(_car(1.0, 0.0), _car(0.0, 1.6)), within=2.0)        # 10 cm: a step under way
    assert not moving(before, _seen(_car(1.0, 0.0), _car(0.0, 1.6)), within=1.2)   # too far off to matter
