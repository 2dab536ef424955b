"""Continuous mode's safety: a car that plans on every scan while it moves can always stop on the path
its plan checked clear, and so keeps the buffer to a car in front of it; the swarm counts motion, not
steps, as progress."""

import asyncio
import dataclasses
import math

import numpy as np
import pytest
from daemon_helpers import loaded_with, sim_service

from carbot.angles import wrap
from carbot.kinematics.bicycle import Bicycle, CarState
from carbot.kinematics.geometry import Pose
from carbot.planner import CarStep, Decision, Footprint
from carbot.planner.motion import Cruise, SpeedBound, obstructions, paths
from carbot.sensors.scan import Scan
from carbot.sim import virtual_time
from carbot.sim.car import SimWorld
from carbot.swarm import run as swarm_run
from carbot.swarm.world import swarm_scene
from carbot.world import A1M8, ground_truth

PERCEPTION_SLACK = 0.03  # m: perception places a car to a few cm (docs/perception.md)
BICYCLE = Bicycle()
TAU = BICYCLE.config.time_constant


def _driven(start_speed: float, commands: list[tuple[float, float]]) -> float:
    """How far the bicycle model goes from `start_speed` under (speed, seconds) commands, then at
    neutral until it stands (as good as: 10 time constants)."""
    state = CarState(0.0, 0.0, 0.0, start_speed)
    for speed, seconds in [*commands, (0.0, 10 * TAU)]:
        state = BICYCLE.drive(state, 0.0, speed / BICYCLE.config.max_speed, seconds)
    return state.x


@pytest.mark.parametrize("length", [0.02, 0.05, 0.1, 0.2, 0.35, 0.5])
@pytest.mark.parametrize("was", [0.0, 0.2, 0.5])
def test_a_car_in_motion_stops_within_the_step_its_plan_checked(length, was):
    """A car that went at `was` m/s until the scan ended and is given a step of `length`: whatever it
    does until the plan runs out, and its stop after, stay within the step."""
    bound = SpeedBound(TAU)
    bound.command(-10.0, was)  # long enough ago that the car goes at `was`
    scan_start, now = 0.0, 0.16  # the scan it planned on, and the plan made at its end
    cruise = Cruise.ahead(bound, now, scan_start, wanted=0.5, horizon=0.25)
    speed, duration = cruise.drive(length, bound, now, scan_start)
    assert speed <= 0.5 and duration <= cruise.horizon
    # Along the step from where the scan began: what it went since, then this plan, then the stop.
    travelled = _driven(was, [(was, now - scan_start), (speed, duration)])
    if speed > 0.0:
        assert travelled <= length + 1e-9
    else:  # it stops at once, on the last plan's path (which its stop was part of): this one is too short
        assert travelled > length - 0.01


def test_a_long_clear_step_is_driven_at_speed_and_a_short_one_slowly():
    bound = SpeedBound(TAU)
    bound.command(-10.0, 0.25)
    cruise = Cruise.ahead(bound, 0.16, 0.0, wanted=0.5, horizon=0.25)
    fast, _ = cruise.drive(0.5, bound, 0.16, 0.0)
    slow, _ = cruise.drive(0.15, bound, 0.16, 0.0)
    assert fast == pytest.approx(cruise.speed) and fast > 0.25  # it speeds up
    assert 0.0 < slow < 0.6 * fast


def test_the_speed_bound_is_never_below_the_cars_speed():
    bound, state, t = SpeedBound(TAU), CarState(0.0, 0.0, 0.0, 0.0), 0.0
    for speed, seconds in [(0.5, 0.1), (0.5, 0.4), (0.1, 0.05), (-0.3, 0.3), (0.0, 0.2), (0.4, 0.16)]:
        bound.command(t, speed)
        for dt in np.linspace(0.0, seconds, 7)[1:]:
            moved = BICYCLE.drive(state, 0.0, speed / BICYCLE.config.max_speed, dt)
            assert abs(moved.speed) <= bound.at(t + dt) + 1e-9
            assert bound.fastest(t, t + dt) >= abs(moved.speed) - 1e-9
        state, t = BICYCLE.drive(state, 0.0, speed / BICYCLE.config.max_speed, seconds), t + seconds


def _position(commands: list[tuple[float, float]], at: float) -> float:
    """Where the bicycle model is `at` s into (speed, seconds) commands, from rest."""
    state, t = CarState(0.0, 0.0, 0.0, 0.0), 0.0
    for speed, seconds in commands:
        part = min(seconds, at - t)
        if part <= 0:
            break
        state, t = BICYCLE.drive(state, 0.0, speed / BICYCLE.config.max_speed, part), t + part
    return state.x


@pytest.mark.parametrize("since, until", [(0.0, 3.0), (0.2, 0.7), (0.55, 0.56), (0.9, 1.5)])
def test_the_speed_bound_drives_as_far_as_the_car(since, until):
    """The way the bound's speed drives over a span (what the heading tracker's turn is counted
    on) is the bicycle model's, whatever the commands."""
    commands = [(0.5, 0.1), (0.5, 0.4), (0.1, 0.05), (0.3, 0.3), (0.0, 0.2), (0.4, 0.16), (0.0, 10 * TAU)]
    bound, t = SpeedBound(TAU), 0.0
    for speed, seconds in commands:
        bound.command(t, speed)
        t += seconds
    assert bound.distance(since, until) == pytest.approx(_position(commands, until) - _position(commands, since),
                                                         abs=1e-4)


def test_a_car_in_motion_keeps_farther_from_the_dividing_lines():
    """The margin: half what a car may drive between another car's seeing it and its plan's end. A
    car at rest may drive a whole step instead (a landing, giving way) at the step speed: its margin
    is that one's."""
    bound = SpeedBound(TAU)
    at_rest = Cruise.ahead(bound, 0.16, 0.0, wanted=0.5, horizon=0.25)
    assert at_rest.speed < 0.2 and at_rest.margin == pytest.approx(0.5 * (0.16 + 0.25) / 2)
    bound.command(-10.0, 0.3)
    rising = Cruise.ahead(bound, 0.16, 0.0, wanted=0.5, horizon=0.25)
    assert rising.margin == pytest.approx((0.3 + 0.16) * (0.16 + 0.25) / 2)
    bound.command(-5.0, 0.5)
    moving = Cruise.ahead(bound, 0.16, 0.0, wanted=0.5, horizon=0.25)
    assert moving.margin == pytest.approx(0.5 * (0.16 + 0.25) / 2)


class StraightAhead:
    """A planner that drives straight at whatever is in front, as far as the planner's own clearance
    check (the dividing line to the car there, the buffer grown by the margin) lets it."""

    def __init__(self, car):
        self.car = car

    def plan(self, seen, returns, state):
        safety = dataclasses.replace(self.car.safety, body_gap=self.car.safety.body_gap + 2 * state.margin)
        heading = float(seen.heading)
        lengths = np.arange(0.5, 0.0, -0.01)
        steps = [CarStep(0.0, float(d), Pose(float(d * math.cos(heading)), float(d * math.sin(heading)), heading))
                 for d in lengths]
        why = obstructions(paths(self.car.bicycle, heading, steps), seen, returns, safety, self.car.footprint)
        clear = next((s for s, w in zip(steps, why) if w is None), None)
        rel = np.array([(n.x, n.y) for n in seen.neighbours]).reshape(-1, 2)
        if clear is None or clear.length < 0.02:
            return Decision("blocked", 0, 1.0, 1.0, 0.0, None, "in front of a car", rel)
        return Decision("step", 0, 1.0, 0.5, 0.5, clear, "straight ahead", rel)


@pytest.mark.slow  # tens of simulated seconds of the car's service
def test_a_continuous_car_driving_at_another_stops_before_the_buffer():
    loaded = loaded_with(controller={"mode": "continuous"})
    service, world, _, _ = sim_service(loaded)
    controller = service.controller
    controller._make_planner = StraightAhead
    controller.planner = StraightAhead(controller.car)
    body = world.scene.cars["a"]
    footprint = Footprint(body.length, body.width)
    gaps, speeds = [], []

    async def main():
        world.place("a", (3.6, 3.0, math.pi))  # facing d at (1.5, 3.0), a metre and a half of floor between
        task = asyncio.ensure_future(service.run(signals=False))
        loop = asyncio.get_running_loop()
        while loop.time() < 30.0:
            await asyncio.sleep(0.02)
            gaps.append(float(footprint.gaps(np.array([world.scene.pose("a")]),
                                             np.array([world.scene.pose("d")]))[0, 0]))
            speeds.append(world.state("a").speed)
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)

    virtual_time.run(main())
    body_gap = loaded.config.safety.body_gap
    assert max(speeds) > 0.3                          # it drove at speed while the way was clear
    assert min(gaps) >= body_gap - PERCEPTION_SLACK   # and slowed down in time
    assert gaps[-1] < body_gap + 0.15                 # it did come up to the buffer
    assert abs(speeds[-1]) < 0.01                     # and stands there


def _watched(moving: bool) -> str:
    """How the swarm's watch ends a run in which no car steps: one car drives round slowly (or not)."""
    scene = swarm_scene("lab6x5", 4, 0)
    world = SimWorld(scene)

    async def main():
        if moving:
            world.command("c0", steering=0.35, speed=0.05)  # a slow circle, never a step
        return await swarm_run._watch(asyncio.Event(), world, [], asyncio.get_running_loop().time(),
                                      limit=2 * swarm_run.STALL_S)

    return virtual_time.run(main())


def test_a_swarm_stalls_when_no_car_moves_not_when_no_car_steps():
    assert _watched(moving=True) == "timeout"
    assert _watched(moving=False) == "stalled"


def test_a_continuous_car_goes_on_through_a_scan_without_the_column_by_a_heading_it_agrees_with():
    # Car a of the dry run's room 5.7 m from the column, the column's returns taken out of its scan (far
    # off, a scan often has none within its silhouette): in continuous mode it plans on by the heading
    # tracked; stepwise, or with a heading the column has not agreed with, it waits for the next scan.
    def seen(mode: str, agrees: bool):
        service, world, _, _ = sim_service(loaded_with(controller={"mode": mode}))
        world.scene.set_pose("a", (1.0, 1.0, 0.3))
        truth = ground_truth(world.scene, "a")
        sensor = A1M8()
        raw = sensor.revolution(world.scene, "a", np.random.default_rng(0))
        angle, distance = sensor.config.body_frame(raw.angle_deg, raw.distance_mm)
        column = np.arctan2(truth.column[1], truth.column[0]) - truth.heading  # body frame
        towards = np.abs(wrap(angle - column)) < np.radians(3.0)
        scan = Scan(1, 0.0, 0.156, angle, np.where(towards, 0.0, distance), np.where(towards, 0, raw.quality),
                    [], len(angle))
        controller = service.controller
        controller.tracker.heading, controller.tracker.agrees = truth.heading, agrees
        controller._driven_blind = 0.0  # the heading tracked, and trusted as a hint (not driven blind for long)

        async def plan():
            return controller._plan(scan).seen

        return virtual_time.run(plan())

    assert seen("continuous", agrees=True).ok
    assert seen("continuous", agrees=False).status == "no_column"
    assert seen("stepwise", agrees=True).status == "no_column"
