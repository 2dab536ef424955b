"""The car's planner: it goes for the place the paper's agent would, as a car can, and gives way when stuck."""

import dataclasses
import functools
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from carbot.daemon.config import load_config
from carbot.formation import plan_step
from carbot.kinematics.bicycle import Bicycle
from carbot.kinematics.geometry import Pose
from carbot.perception import Neighbour, Perception, Wall
from carbot.planner import CarModel, PlanState, StepPlanner
from carbot.planner.decide import (
    GOAL_PRECISION,
    GOAL_TOLERANCE,
    LANDING_CELL,
    LANDING_FRACTIONS,
    LANDING_LONGEST,
    LOOK_NEAR,
    STEP_OVERHEAD,
    _two_arc_landings,
    _two_arcs,
    decide,
    look_closer,
)
from carbot.planner.motion import REVERSE_PENALTY, Footprint, arcs, reach

LOADED = load_config(None)  # the defaults: square4, 1.5 m side
CONFIG = LOADED.config
TARGETS = LOADED.formation.targets(CONFIG.params)
CAR = Footprint(CONFIG.perception.car_length, CONFIG.perception.car_width)
PLACE = np.array([3.0, 3.0])  # the free corner of the square the others stand in
OTHERS = np.array([[1.5, 1.5], [3.0, 1.5], [1.5, 3.0]])
ROOM = (6.0, 5.0)


def _seen(me, heading: float, others=OTHERS) -> Perception:
    """What a car at `me` facing `heading` perceives of the others (relative, global frame) and the walls."""
    rel = np.asarray(others) - me
    neighbours = tuple(Neighbour(float(x), float(y), float(math.hypot(x, y)), float(math.atan2(y, x)), 0.0, 20)
                       for x, y in rel)
    walls = (Wall("east", ROOM[0] - me[0], 50), Wall("west", me[0], 50), Wall("north", ROOM[1] - me[1], 50),
             Wall("south", me[1], 50))
    return Perception("ok", heading, None, neighbours, walls, 300)


def _planner(reverse, warm_goal=False):
    controller = dataclasses.replace(CONFIG.controller, warm_goal=warm_goal)
    return StepPlanner(CarModel(TARGETS, CONFIG.params, controller, CONFIG.safety, CAR, Bicycle(CONFIG.vehicle),
                                reverse, CONFIG.perception.column_size))


def _decide(me, heading, reverse=False, give_way=False, others=OTHERS):
    return _planner(reverse).plan(_seen(me, heading, others), np.empty((0, 2)), PlanState(give_way=give_way))


def _true_distance_after(me, decision) -> float:
    end = np.array([decision.step.end.x, decision.step.end.y])
    return float(np.hypot(*(me + end - PLACE)))


@pytest.mark.parametrize("heading", [0.0, math.pi / 2, math.pi, -math.pi / 2, 2.5])
def test_from_any_heading_the_car_drives_and_its_way_to_the_place_gets_shorter(heading):
    me = np.array([4.2, 3.6])
    decision = _decide(me, heading)
    assert decision.kind == "step"
    assert decision.target is not None and decision.cost > CONFIG.params.delta
    assert abs(decision.step.steering) <= CONFIG.vehicle.max_steering
    assert decision.step.distance > 0  # no reverse on this ESC
    # The way a car must drive to the place (a full-lock turn, then straight) is shorter from where the step ends.
    radius, goal = Bicycle(CONFIG.vehicle).tightest_circle(), PLACE - me
    end = decision.step.end
    before = reach(np.array([[0.0, 0.0, heading]]), goal, radius, False)[0]
    after = reach(np.array([[end.x, end.y, end.yaw]]), goal, radius, False)[0]
    assert after < before - 0.5 * decision.step.length


def test_with_its_place_straight_ahead_it_drives_straight_towards_it():
    me = np.array([4.0, 3.0])
    decision = _decide(me, math.pi)  # facing west, the place 1 m ahead
    assert decision.kind == "step"
    assert abs(decision.step.steering) < 0.05
    assert _true_distance_after(me, decision) < 1.0 - 0.9 * decision.step.length


def test_with_its_place_right_behind_it_reverses_if_it_may():
    me = np.array([3.6, 3.0])
    decision = _decide(me, 0.0, reverse=True)  # facing east, the place 0.6 m behind
    assert decision.kind == "step" and decision.step.distance < 0
    assert _true_distance_after(me, decision) < 0.6


def test_in_its_place_it_holds():
    assert _decide(PLACE, 0.3).kind == "converged"


def test_blocked_it_holds_and_once_patience_is_out_it_gives_way_to_more_room():
    # Facing west, a fourth car standing on its place close ahead and to one side: nothing it may do
    # brings it nearer its goal.
    other, reverse = (-0.45, -0.3), False
    me = np.array([3.0, 3.0]) - other
    others = np.vstack([OTHERS, [[3.0, 3.0]]])
    blocked = _decide(me, math.pi, reverse=reverse, others=others)
    assert blocked.kind == "blocked" and blocked.step is None
    given = _decide(me, math.pi, reverse=reverse, give_way=True, others=others)
    assert given.kind == "give_way" and given.step is not None
    here = np.array([[0.0, 0.0, math.pi]])
    there = np.array([[given.step.end.x, given.step.end.y, given.step.end.yaw]])
    car = np.array([[*other, 0.0]])
    assert CAR.gaps(there, car)[0, 0] > CAR.gaps(here, car)[0, 0]


@pytest.mark.parametrize("side", [0.08, -0.08])
def test_a_car_just_beside_its_place_shuffles_into_it_instead_of_driving_round(side):
    # Facing east with its place 8 cm to one side: at full lock it turns on a 0.7 m circle, so a
    # loop round would take ~4.5 m. Forward and back a little (a shuffle) takes well under 1 m.
    me, heading, driven = PLACE - (0.0, side), 0.0, 0.0
    for _ in range(4):
        decision = _decide(me, heading, reverse=True)
        if decision.kind == "converged":
            break
        assert decision.kind == "step" and decision.step.length <= 0.3
        me = me + (decision.step.end.x, decision.step.end.y)
        heading, driven = decision.step.end.yaw, driven + decision.step.length
    assert decision.kind == "converged"
    assert np.hypot(*(me - PLACE)) < 0.05
    assert driven < 1.0


def _holding(me, heading, returns=None):
    """The decision of a car that was holding in its place."""
    returns = np.empty((0, 2)) if returns is None else returns
    return _planner(True).plan(_seen(me, heading), returns, PlanState(converged=True))


def test_a_car_holding_8_cm_off_its_place_settles_into_it():
    # 8 cm beside its place, D is between delta and the hysteresis' threshold: held there, it
    # would leave its D on the truth above delta for good. It shuffles in instead.
    me, heading = PLACE + (0.08, 0.0), math.pi / 2
    decision = _holding(me, heading)
    assert decision.kind == "step" and decision.reason.startswith("settling")
    assert CONFIG.params.delta < decision.cost < CONFIG.params.delta * CONFIG.controller.resume_factor
    for _ in range(3):  # once it steps it is no longer in its place: the ordinary planner lands it
        me = me + (decision.step.end.x, decision.step.end.y)
        heading = decision.step.end.yaw
        decision = _decide(me, heading, reverse=True)
        if decision.kind == "converged":
            break
    assert decision.kind == "converged"
    assert np.hypot(*(me - PLACE)) < 0.05


def test_a_car_holding_off_its_place_with_no_way_to_settle_in_holds_rather_than_being_blocked():
    # Returns all round it, 5 cm from its outline: no step is clear. Out of its place it is blocked
    # (and would in time give way); holding, it just stays in its place.
    ring = np.radians(np.arange(0.0, 360.0, 2.0))
    returns = np.column_stack([0.3 * np.cos(ring), 0.3 * np.sin(ring)])
    assert _holding(PLACE + (0.08, 0.0), math.pi / 2, returns).kind == "converged"
    assert _decide(PLACE + (0.12, 0.0), math.pi / 2, reverse=True).kind == "step"
    out = _planner(True).plan(_seen(PLACE + (0.12, 0.0), math.pi / 2), returns, PlanState())
    assert out.kind == "blocked"


# The search for the goal started at the last plan's goal ends where the search from the car does.
# Two searches stop where the agent's next step would be shorter than GOAL_PRECISION, but not at one point:
# near the minimum D is flat, and where each stops depends on the way it came. The car cannot tell goals
# within GOAL_TOLERANCE apart (it has landed); twice that is allowed here.
TOLERANCE = 2 * GOAL_TOLERANCE


def _stops_there(goal, others=OTHERS) -> bool:
    """The paper's agent at `goal` (absolute) takes no step of GOAL_PRECISION or more: the search may end there."""
    step = plan_step(np.asarray(others) - goal, TARGETS, CONFIG.params, "single")
    return step.mode != "move" or step.speed * step.step_time < GOAL_PRECISION


def _goal_at(me, heading=0.0, others=OTHERS, last=None):
    """The absolute goal of the decision at `me`, started warm from `last` if given."""
    decision = decide(_seen(me, heading, others), np.empty((0, 2)), _planner(False).car, PlanState(), last)
    assert decision.goal is not None
    return decision, me + decision.goal


@pytest.mark.parametrize("start", [(4.2, 3.6), (1.0, 4.2), (4.5, 0.8), (2.4, 2.2)])
def test_a_car_on_its_way_ends_its_search_where_it_would_from_scratch(start):
    """Along the way a car drives, each plan started warm from the last finds the goal the cold search does."""
    planner = _planner(False, warm_goal=True)
    me = np.array(start)
    for _ in range(6):
        warm = planner.plan(_seen(me, 0.3), np.empty((0, 2)), PlanState())
        if warm.goal is None:  # converged
            break
        _, cold_goal = _goal_at(me, 0.3)
        assert np.hypot(*(me + warm.goal - cold_goal)) <= TOLERANCE
        assert _stops_there(me + warm.goal)
        me = me + 0.25 * (cold_goal - me) / max(1.0, float(np.hypot(*(cold_goal - me))))


def test_the_last_goal_moves_with_the_cars():
    """The others all moved 20 cm: the warm start is carried with them and the goal is found beside them again."""
    me = np.array([4.2, 3.6])
    last, _ = _goal_at(me)
    shift = np.array([0.2, -0.1])
    _, cold = _goal_at(me, others=OTHERS + shift)
    _, warm = _goal_at(me, others=OTHERS + shift, last=last)
    assert np.hypot(*(warm - cold)) <= TOLERANCE
    assert _stops_there(warm, OTHERS + shift)
    assert np.hypot(*(warm - (PLACE + shift))) < 0.1


def test_a_last_goal_no_better_than_here_is_not_used():
    """A last goal where D is higher than at the car (here: the car's own place of a moment ago, far off its
    target) is dropped, and the search starts from the car, to the last bit."""
    me = np.array([2.4, 2.2])
    far, _ = _goal_at(np.array([4.2, 3.6]))
    stale = dataclasses.replace(far, goal=np.array([-1.2, 1.5]))  # among the others: worse than here
    cold, cold_goal = _goal_at(me)
    warm, warm_goal = _goal_at(me, last=stale)
    assert np.array_equal(warm_goal, cold_goal)
    assert warm.step == cold.step


def test_a_last_goal_among_cars_that_have_moved_since_is_not_used():
    """One of the others has moved 10 cm (7 cm about the centroid): the last goal may no longer lie where the
    search from the car ends, so it starts from the car, to the last bit. Creeping 3 cm a plan counts up to
    that too: the cars are compared with where they were when the search last started from the car (about
    their centroid: one car moved by c moves 2c/3 from it)."""
    me = np.array([4.2, 3.6])
    last, _ = _goal_at(me)
    moved = OTHERS + [[0.1, 0.0], [0.0, 0.0], [0.0, 0.0]]
    _, cold_goal = _goal_at(me, others=moved)
    _, warm_goal = _goal_at(me, others=moved, last=last)
    assert np.array_equal(warm_goal, cold_goal)
    planner = _planner(False, warm_goal=True)
    planner.plan(_seen(me, 0.3), np.empty((0, 2)), PlanState())
    searched = OTHERS - me
    for creep in (0.03, 0.06, 0.09, 0.12):
        others = OTHERS + [[creep, 0.0], [0.0, 0.0], [0.0, 0.0]]
        decision = planner.plan(_seen(me, 0.3, others), np.empty((0, 2)), PlanState())
        if creep == 0.09:  # 6 cm off where it was: beyond STILL, the search starts from the car again
            searched = others - me
        assert np.array_equal(decision.goal_cars, searched)


def test_a_last_plan_with_other_cars_seen_is_not_used():
    me = np.array([4.2, 3.6])
    last, _ = _goal_at(me, others=OTHERS[:2])
    cold, cold_goal = _goal_at(me)
    _, warm_goal = _goal_at(me, last=last)
    assert np.array_equal(warm_goal, cold_goal)
    assert math.isfinite(cold.cost)


@settings(max_examples=40, deadline=None)
@given(st.floats(0.6, 5.4), st.floats(0.6, 4.4), st.floats(-1.5, 1.5), st.floats(-1.5, 1.5))
def test_a_last_goal_anywhere_is_used_only_where_the_search_may_start(x, y, dx, dy):
    """Wherever the last goal lies, the search either ignores it, and ends where the search from the car
    does to the last bit, or starts there, a place of the same target and no higher D, and ends where the
    agent stops."""
    me = np.array([x, y])
    assume(np.hypot(*(OTHERS - me).T).min() > CONFIG.params.r_s)  # nearer, other tests cover it
    cold, cold_goal = _goal_at(me)
    stale = dataclasses.replace(cold, goal=np.array([dx, dy]))  # the same cars seen: it starts right there
    _, warm_goal = _goal_at(me, last=stale)
    if not np.array_equal(warm_goal, cold_goal):
        start = plan_step(OTHERS - (me + stale.goal), TARGETS, CONFIG.params, "single")
        assert start.target == cold.target and start.cost <= cold.cost
        assert _stops_there(warm_goal)


SPOTS_OFF_THE_PLACE = [(0.25, -0.2), (0.25, 0.2), (0.21, -0.25), (0.15, -0.3), (0.3, -0.15), (0.35, 0.2),
                       (0.0, 0.3), (0.0, -0.5), (-0.3, 0.2)]


@pytest.mark.parametrize("mode", ["stepwise", "continuous"])
@pytest.mark.parametrize("off", SPOTS_OFF_THE_PLACE)
def test_a_car_close_behind_or_beside_its_place_gets_there_in_a_few_short_arcs(mode, off):
    """Its place 0.3-0.5 m off, behind or beside, facing east: no arc lands on it, nor (mostly) do two
    short ones, and the way round its turning circle is ~4.5 m. Three short arcs (a three-point turn) get
    there in well under half that. Stepwise, each plan is driven whole; continuous, planned anew every
    scan, a scan's worth of each (a whole step of one that says it is a manoeuvre). Without three-arc
    landings stepwise cars were blocked at four of these spots ("no step brings it nearer its goal"), and
    continuous ones swung for good between backing towards the place and setting off round the circle."""
    controller = dataclasses.replace(CONFIG.controller, mode=mode)
    planner = StepPlanner(CarModel(TARGETS, CONFIG.params, controller, CONFIG.safety, CAR, Bicycle(CONFIG.vehicle),
                                   True, CONFIG.perception.column_size))
    me, heading, bicycle, driven = PLACE + off, 0.0, Bicycle(CONFIG.vehicle), 0.0
    scan_worth = 0.08  # m: what a car at 0.5 m/s drives in one revolution of the lidar
    for _ in range(40):
        decision = planner.plan(_seen(me, heading), np.empty((0, 2)), PlanState())
        if decision.kind == "converged":
            break
        assert decision.kind == "step"
        step = decision.step
        whole = mode == "stepwise" or decision.manoeuvre
        distance = step.distance if whole else float(np.clip(step.distance, -scan_worth, scan_worth))
        end = bicycle.advance(Pose(float(me[0]), float(me[1]), heading), step.steering, distance)
        me, heading, driven = np.array([end.x, end.y]), end.yaw, driven + abs(distance)
    assert decision.kind == "converged"
    assert driven < 1.5


@functools.cache
def _every_pair(config):
    """Where every pair of landing arcs ends (J x J x 2, from the first's start) and what it costs, by brute
    force: the second arcs driven by the bicycle from each first arc's end, not composed in its frame."""
    bicycle = Bicycle(config)
    first = arcs(bicycle, 0.0, LANDING_LONGEST, True, fractions=LANDING_FRACTIONS)
    ends = np.array([end[:2] + arcs(bicycle, end[2], LANDING_LONGEST, True, fractions=LANDING_FRACTIONS).ends[:, :2]
                     for end in first.ends])
    driven = np.abs(first.distance) * np.where(first.distance < 0, REVERSE_PENALTY, 1.0)
    return ends, driven[:, None] + STEP_OVERHEAD + driven[None, :]


@settings(max_examples=60, deadline=None)
@given(st.floats(-0.8, 0.8), st.floats(-0.8, 0.8), st.floats(-math.pi, math.pi))
def test_two_arcs_said_to_land_on_a_point_do(x, y, yaw):
    """The table of where two landing arcs take a car (looked up, not searched): what it gives for a point
    is what the cheapest pair that ends within GOAL_TOLERANCE of it costs, give or take the pairs that end
    near the tolerance's edge (within two cells' diagonals of it), and inf only where no pair lands."""
    config = CONFIG.vehicle
    ends, cost = _every_pair(config)
    off = np.hypot(ends[..., 0] - x, ends[..., 1] - y)
    edge = 2 * LANDING_CELL * math.sqrt(2)
    start = np.array([[1.0, 2.0, yaw]])  # where the two arcs start: the point (x, y) is in its frame
    point = start[0, :2] + (x * math.cos(yaw) - y * math.sin(yaw), x * math.sin(yaw) + y * math.cos(yaw))
    said = _two_arcs(start, point, _two_arc_landings(config, True))[0]
    assert said >= cost[off <= GOAL_TOLERANCE].min(initial=np.inf)         # no pair is cheaper than it lands
    assert said <= cost[off <= GOAL_TOLERANCE - edge].min(initial=np.inf)  # none that surely lands is missed
    if np.isfinite(said):
        assert (cost[off <= GOAL_TOLERANCE] == said).any()               # it is what a pair that lands costs


def test_a_car_that_cannot_tell_north_drives_for_a_closer_look_at_the_column():
    # North not known: the car drives to LOOK_DISTANCE from the corner's object the tracker thinks
    # likeliest, on its diagonal into the room, each step checked against the walls as any other.
    planner = _planner(reverse=True)
    column = np.array([5.5, 4.5])  # the north-east corner's column, 0.5 m from both walls
    me, heading = np.array([1.2, 1.0]), 2.5  # facing away
    for _ in range(20):
        seen = dataclasses.replace(_seen(me, heading, others=np.empty((0, 2))), column=tuple(column - me))
        decision = look_closer(seen, np.empty((0, 2)), planner.car, PlanState())
        if decision.step is None:
            break
        assert decision.kind == "step" and "looking closer" in decision.reason
        end = decision.step.end
        me, heading = me + (end.x, end.y), end.yaw
        assert 0.2 < me[0] < ROOM[0] - 0.2 and 0.2 < me[1] < ROOM[1] - 0.2
    assert decision.reason == "close enough to the column for a look at it"
    assert np.hypot(*(column - me)) < LOOK_NEAR


def _legs(centres, radius=0.07, count=12):
    """A person's legs as the lidar's returns: points round each (relative, global frame)."""
    angles = np.linspace(0.0, 2 * math.pi, count, endpoint=False)
    return np.vstack([np.column_stack([x + radius * np.cos(angles), y + radius * np.sin(angles)])
                      for x, y in centres])


def test_blocked_by_a_person_it_gives_way_from_the_person_not_only_from_the_cars():
    # A person stands between the car and its place, waiting for the car to move (as people do); a
    # car stands 0.9 m behind it. Giving way, it makes room from the person: from the cars alone, it
    # stepped 3 cm, and it waited so beside a person for 140 s (furnished square, seed 19).
    me, heading = np.array([2.4, 3.0]), 0.0  # facing east, its place 0.6 m ahead
    legs = _legs([(0.4, 0.13), (0.4, -0.13)])
    planner = _planner(reverse=True)  # forward only, every step would close on the person
    blocked = planner.plan(_seen(me, heading), legs, PlanState())
    assert blocked.kind == "blocked" and "lidar" in blocked.reason
    given = planner.plan(_seen(me, heading), legs, PlanState(give_way=True))
    assert given.kind == "give_way" and given.step is not None
    here = np.array([[0.0, 0.0, heading]])
    there = np.array([[given.step.end.x, given.step.end.y, given.step.end.yaw]])
    assert CAR.distance(legs, there).min() > CAR.distance(legs, here).min() + 0.05
