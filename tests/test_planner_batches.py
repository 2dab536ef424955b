"""The planner works on many steps at once, and checks them a few at a time: neither may change a verdict.

What a step is (where an arc ends) and whether it is clear must not depend on
which other steps are worked out with it: the cheap cycle (docs/daemon.md,
"The control cycle's cost") computes all arcs in one call and checks the best
few first.
"""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from carbot.kinematics.bicycle import Bicycle
from carbot.kinematics.geometry import Pose
from carbot.perception import Neighbour, Perception, Wall
from carbot.planner.config import SafetyConfig
from carbot.planner.motion import Footprint, arcs, obstructions, paths

CAR = Footprint(0.45, 0.30)
SAFETY = SafetyConfig()
BICYCLE = Bicycle()

yaw = st.floats(-math.pi, math.pi, allow_nan=False)
steering = st.floats(-0.5, 0.5, allow_nan=False)
distance = st.floats(-1.0, 1.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(st.tuples(st.floats(-3, 3), st.floats(-3, 3), yaw), st.lists(steering, min_size=1, max_size=6),
       st.lists(distance, min_size=1, max_size=8))
def test_arcs_worked_out_together_end_where_each_alone_does_to_the_last_bit(start, steerings, distances):
    start = Pose(*start)
    together = BICYCLE.along_arcs(start, steerings, np.array(distances))
    for k, a in enumerate(steerings):
        assert np.array_equal(together[k], BICYCLE.along(start, a, np.array(distances)))
        for d, end in zip(distances, together[k]):
            assert np.array_equal(end, BICYCLE.advance(start, a, d))


def test_the_arcs_to_choose_from_are_every_steering_for_every_length_forward_and_back():
    steps = arcs(BICYCLE, 0.3, 0.4, reverse=True, steerings=5, fractions=(1.0, 0.5))
    assert len(steps) == 5 * 4
    limit = BICYCLE.config.max_steering
    assert sorted(set(steps.steering.tolist())) == np.linspace(-limit, limit, 5).tolist()
    for k in range(len(steps)):
        step = steps.step(k)
        assert step.distance in (0.4, 0.2, -0.4, -0.2)
        assert tuple(step.end) == tuple(BICYCLE.advance(Pose(0.0, 0.0, 0.3), step.steering, step.distance))
    assert len(arcs(BICYCLE, 0.3, 0.4, reverse=False, steerings=5, fractions=(1.0, 0.5))) == 5 * 2


car = st.tuples(st.floats(-2.0, 2.0), st.floats(-2.0, 2.0), yaw)
point = st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0))


@settings(max_examples=150, deadline=None)
@given(yaw, st.lists(car, max_size=4), st.lists(point, max_size=40), st.floats(0.8, 3.0), st.floats(0.05, 0.5),
       st.integers(0, 10_000))
def test_a_step_is_judged_alike_alone_and_among_others(heading, cars, points, wall, length, pick):
    seen = Perception("ok", heading, (1.0, 1.2), tuple(_neighbour(c) for c in cars),
                      (Wall("north", wall, 40), Wall("west", wall + 0.5, 40)))
    returns = np.array(points, dtype=float).reshape(-1, 2)
    steps = arcs(BICYCLE, heading, length, reverse=True)
    every = [steps.step(k) for k in range(len(steps))]
    together = obstructions(paths(BICYCLE, heading, every), seen, returns, SAFETY, CAR)
    few = [every[(pick + k * 7) % len(every)] for k in range(3)]  # a few of them, anywhere in the list
    alone = obstructions(paths(BICYCLE, heading, few), seen, returns, SAFETY, CAR)
    assert alone == [together[every.index(step)] for step in few]


def _neighbour(pose) -> Neighbour:
    x, y, yaw = pose
    return Neighbour(x, y, math.hypot(x, y), math.atan2(y, x), yaw, 20)
