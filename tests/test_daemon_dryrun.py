"""The service in the simulated room, on the simulated clock: it drives the car into its place,
and it stops the car whenever it loses what it needs."""

import asyncio
import dataclasses
import math

import numpy as np
import pytest
from daemon_helpers import SilentNotifier, loaded_with, sim_service

from carbot.angles import wrap
from carbot.perception import Perception
from carbot.sim import virtual_time
from carbot.sim.dryrun import dry_run, load_world, measure
from carbot.sim.dryrun import sim_service as build_service
from carbot.telemetry import NullTelemetry

pytestmark = pytest.mark.slow  # real time, processes or the fakes' I/O

PERCEPTION_SLACK = 0.03  # m: perception places a car to a few cm (docs/perception.md)


@pytest.mark.parametrize("reverse", ["disabled", "double_tap"])
def test_the_car_drives_into_the_free_place(reverse):
    loaded = loaded_with(drive={"throttle": {"reverse": reverse}})
    world, car = load_world(loaded)
    service = build_service(loaded, world, car, NullTelemetry(), SilentNotifier())
    result = virtual_time.run(dry_run(service, world, car, 100, False, None))
    assert result.state == "converged"
    assert result.true_cost < loaded.config.params.delta  # measured on the ground truth, not on belief
    assert result.shape_error < 0.1
    assert result.closest_bodies >= loaded.config.safety.body_gap - PERCEPTION_SLACK


def test_continuous_mode_gets_there_too():
    loaded = loaded_with(controller={"mode": "continuous"})
    world, car = load_world(loaded)
    service = build_service(loaded, world, car, NullTelemetry(), SilentNotifier())
    result = virtual_time.run(dry_run(service, world, car, 400, False, 300.0))
    assert result.state == "converged"
    assert result.true_cost < 2 * loaded.config.params.delta


def test_a_converged_car_resumes_when_pushed_out_of_place():
    loaded = loaded_with(drive={"throttle": {"reverse": "double_tap"}})
    service, world, _, _ = sim_service(loaded)
    car = loaded.config.dry_run.car
    states = []

    async def main():
        task = asyncio.ensure_future(service.run(signals=False))
        loop = asyncio.get_running_loop()
        while not service.controller.in_place and loop.time() < 100:
            await asyncio.sleep(0.1)
        x, y, yaw = world.scene.pose(car)
        world.place(car, (x + 0.6, y, yaw))  # somebody carries the car away
        service.controller.listeners.append(lambda c: states.append(c.state))
        while not (states and states[-1] == "converged" and "moving" in states) and loop.time() < 300:
            await asyncio.sleep(0.1)
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)
        return measure(loaded, world, car, "converged", service.controller.steps, 0.0)

    result = virtual_time.run(main())
    assert "moving" in states
    assert result.true_cost < loaded.config.params.delta


def test_a_car_in_its_place_does_not_leave_it_on_one_scan_that_misplaces_a_car(monkeypatch):
    # One scan puts a neighbour 0.5 m off (two cars seen as one, say): the car looks again, sees it
    # back where it was, and stays; the same misfit in every scan would send it off.
    from carbot.daemon import controller as controller_module
    real, misfits = controller_module.perceive, []

    def perceive(*args, **kwargs):
        seen = real(*args, **kwargs)
        if seen.ok and seen.neighbours and service.controller.in_place and len(misfits) < 1:
            first = seen.neighbours[0]
            misfits.append(first)
            seen = dataclasses.replace(seen, neighbours=(dataclasses.replace(first, x=first.x + 0.5),)
                                       + seen.neighbours[1:])
        return seen

    monkeypatch.setattr(controller_module, "perceive", perceive)
    service, world, _, _ = sim_service(loaded_with())
    steps = []

    def watch() -> bool:
        if misfits and not steps:
            steps.append(service.controller.steps)
        return bool(steps) and asyncio.get_running_loop().time() > 40.0

    _run_until(service, watch)
    assert misfits, "the car never reached its place"
    assert service.controller.steps == steps[0] and service.controller.in_place


def _run_until(service, condition, limit=120.0):
    """Run the service on the simulated clock until condition() holds; returns the time it did."""
    async def main():
        task = asyncio.ensure_future(service.run(signals=False))
        loop = asyncio.get_running_loop()
        start = loop.time()
        while not condition() and loop.time() - start < limit:
            await asyncio.sleep(0.01)
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)
        return loop.time()
    return virtual_time.run(main())


def test_lidar_lost_mid_step_stops_the_car_within_0_3_s():
    service, world, lidar, _ = sim_service(loaded_with())
    car = "a"
    log = {}
    held = []
    service.controller.listeners.append(lambda c: c.state == "holding" and "unplugged" in log and held.append(c.reason))

    def fault_then_watch() -> bool:
        now = asyncio.get_running_loop().time()
        commanded = world._cars[car].speed
        if "unplugged" not in log and service.controller.state == "moving" and commanded != 0:
            lidar.unplug(5.0)
            log["unplugged"] = now
        if "unplugged" in log and commanded == 0.0 and "neutral" not in log:
            log["neutral"] = now
        return "neutral" in log and service.controller.state == "holding"

    _run_until(service, fault_then_watch)
    assert log["neutral"] - log["unplugged"] <= 0.3
    assert held and "lidar lost" in held[0]


def test_lost_heading_holds_without_moving(monkeypatch):
    service, world, _, _ = sim_service(loaded_with())
    start = world.scene.pose("a")
    blind = Perception("no_column", reason="the column is hidden")
    monkeypatch.setattr("carbot.daemon.controller.perceive", lambda *a, **k: blind)
    _run_until(service, lambda: False, limit=10.0)
    assert service.controller.state in ("holding", "stopping")
    assert service.controller.steps == 0
    assert np.allclose(world.scene.pose("a"), start)


def _hide_the_column_after_a_step(service, world):
    """A screen set up between the column and the car's side of the room once the car has driven a
    step (its heading tracked by then): 1.6 m long, so no car's outline fits it."""
    column = np.asarray(world.scene.column_centre)
    towards_the_car = np.array([-0.86, -0.51])  # from the column (the NE corner) to the free place and the car

    def hide() -> None:
        if service.controller.steps >= 1 and not hide.done:
            yaw = math.atan2(towards_the_car[1], towards_the_car[0]) + math.pi / 2
            world.scene.add_box(tuple(column + 0.45 * towards_the_car), (1.6, 0.05), yaw)
            hide.done = True
    hide.done = False
    return hide


def test_with_the_column_hidden_mid_run_the_car_drives_on_by_the_walls_into_its_place():
    loaded = loaded_with()
    service, world, _, _ = sim_service(loaded)
    hide = _hide_the_column_after_a_step(service, world)
    blind_steps = []

    def watch() -> bool:
        hide()
        cycle = service.controller.last_cycle
        if hide.done and cycle is not None and cycle.decision is not None and not cycle.seen.column_seen:
            blind_steps.append(service.controller.steps)
        return service.controller.state == "converged"

    _run_until(service, watch)
    assert hide.done and blind_steps, "the column was hidden and the car planned without it"
    result = measure(loaded, world, "a", "converged", service.controller.steps, 0.0)
    assert result.true_cost < loaded.config.params.delta
    assert result.closest_bodies >= loaded.config.safety.body_gap - PERCEPTION_SLACK


def test_with_the_column_hidden_longer_than_column_hidden_s_the_car_holds():
    service, world, _, _ = sim_service(loaded_with(safety={"column_hidden_s": 1.0}))
    hide = _hide_the_column_after_a_step(service, world)
    held = []  # (when, steps) of every hold for the column once it was hidden

    def on_state(c) -> None:
        if hide.done and c.state == "holding" and "no_column" in c.reason:
            held.append((asyncio.get_running_loop().time(), c.steps))

    service.controller.listeners.append(on_state)
    _run_until(service, lambda: hide() or (bool(held) and asyncio.get_running_loop().time() > held[0][0] + 5.0))
    assert held, "the car never held for the hidden column"
    assert service.controller.steps == held[0][1]  # and it did not move on


def test_a_car_in_its_place_keeps_its_heading_however_long_the_column_stays_hidden():
    # Standing still, its heading cannot drift: the clock of column_hidden_s runs only while it drives.
    service, world, _, _ = sim_service(loaded_with(safety={"column_hidden_s": 1.0}))
    hide = _hide_the_column_after_a_step(service, world)
    hidden = {}

    def watch() -> bool:
        now = asyncio.get_running_loop().time()
        if service.controller.in_place and "at" not in hidden:
            hide()  # the car in its place: now the screen goes up
            hidden["at"] = now
        return "at" in hidden and now > hidden["at"] + 10.0

    states = []
    service.controller.listeners.append(lambda c: "at" in hidden and states.append((c.state, c.reason)))
    _run_until(service, watch)
    assert "at" in hidden, "the car never reached its place"
    cycle = service.controller.last_cycle
    assert not cycle.perceived.ok and cycle.seen.ok, "the column was not hidden, or the heading was lost"
    assert all(state != "holding" for state, _ in states), states
    assert service.controller.in_place


def test_a_car_turned_by_hand_with_the_column_hidden_finds_its_heading_again():
    """A tracked heading that is off (the car turned by hand, a turn misjudged while driving) puts the
    column where the scan sees none. Standing still, the car would never correct it: it is dropped
    for the corners the scan sees empty, and the car goes on, not held for good."""
    service, world, _, _ = sim_service(loaded_with())
    hide = _hide_the_column_after_a_step(service, world)
    turned = {}

    def watch() -> bool:
        now = asyncio.get_running_loop().time()
        if service.controller.in_place and "at" not in turned:
            hide()
            x, y, yaw = world.scene.pose("a")
            world.place("a", (x, y, yaw + 0.25))  # beyond what the walls let a hint be off
            world.place("b", (1.5, 2.2, 0.0))  # out of the way to the south-west corner: three corners seen empty
            turned["at"] = now
        cycle = service.controller.last_cycle
        return "at" in turned and now > turned["at"] + 1.0 and cycle.seen.ok

    _run_until(service, watch, limit=60.0)
    assert "at" in turned, "the car never reached its place"
    cycle = service.controller.last_cycle
    assert cycle.seen.ok and not cycle.seen.column_seen, "the column was not hidden, or the heading not found"
    assert abs(wrap(cycle.seen.heading - world.scene.pose("a")[2])) < 0.05


def test_pigpio_lost_holds_then_recovers():
    service, world, _, drive = sim_service(loaded_with())
    seen = []
    service.controller.listeners.append(lambda c: seen.append((c.state, c.reason)))

    def lose_then_heal() -> bool:
        if service.controller.steps == 2 and not drive.lost and not any("pigpio" in r for _, r in seen):
            drive.lost = True
        if any("pigpio lost" in r for _, r in seen) and drive.lost:
            drive.lost = False
        return service.controller.state == "converged"

    _run_until(service, lose_then_heal)
    lost = next(k for k, (s, r) in enumerate(seen) if s == "holding" and "pigpio lost" in r)
    assert ("converged", "D < 0.05") in seen[lost:]


def test_estop_holds_until_resume():
    service, world, _, _ = sim_service(loaded_with())
    marks = {}

    def estop_then_resume() -> bool:
        now = asyncio.get_running_loop().time()
        c = service.controller
        if "stop" not in marks and c.state == "moving":
            c.estop()
            marks["stop"], marks["steps"] = now, c.steps
        if "stop" in marks and "resume" not in marks and now - marks["stop"] > 3.0:
            marks["pose"] = world.scene.pose("a")
            marks["held"] = c.reason
            c.resume()
            marks["resume"] = now
        return c.state == "converged"

    _run_until(service, estop_then_resume)
    assert marks["held"] == "e-stop"
    assert service.controller.steps > marks["steps"]


def test_ready_after_arming_and_status_follows_the_state():
    notifier = SilentNotifier()
    service, *_ = sim_service(loaded_with(), notifier)
    _run_until(service, lambda: service.controller.state == "converged")
    assert notifier.said.index("READY") > notifier.said.index("STATUS=arming")
    assert "STATUS=converged: " in [s[:len("STATUS=converged: ")] for s in notifier.said]
    assert notifier.said[-1] == "STOPPING"


@pytest.mark.parametrize("mode", ["stepwise", "continuous"])
def test_a_stop_in_the_instant_a_scan_completes_still_stops_the_service(mode):
    """SIGTERM cancels the control task. A cancel that comes in the same loop turn as the scan the
    controller awaits must not be lost (Python 3.11's asyncio.wait_for drops it: CPython gh-86296)."""
    for scan_number in range(2, 14):
        service, world, lidar, _ = sim_service(loaded_with(controller={"mode": mode}))

        async def main(service=service, lidar=lidar, scan_number=scan_number):
            task = asyncio.ensure_future(service.run(signals=False))
            notify = lidar._notify

            def notify_then_stop() -> None:
                notify()
                if lidar._seq == scan_number:
                    task.cancel()

            lidar._notify = notify_then_stop
            loop = asyncio.get_running_loop()
            while not task.done() and loop.time() < 30.0:
                await asyncio.sleep(0.01)
            ended = task.done()
            task.cancel()
            await asyncio.gather(task, return_exceptions=True)
            return ended

        assert virtual_time.run(main()), f"{mode}: a stop at scan {scan_number} was lost"
        assert world._cars["a"].speed == 0.0


def test_a_car_does_not_step_while_a_car_near_it_is_moving():
    service, world, _, drive = sim_service(loaded_with())
    marks: dict[str, float] = {}
    starts: list[float] = []
    drive_step = drive.drive_step

    async def recorded(*args):
        starts.append(asyncio.get_running_loop().time())
        await drive_step(*args)

    drive.drive_step = recorded

    def push_d_once_a_is_near() -> bool:
        now = asyncio.get_running_loop().time()
        a, d = np.array(world.scene.pose("a")[:2]), np.array(world.scene.pose("d")[:2])
        if "d" not in marks and service.controller.state == "settling" and np.hypot(*(a - d)) < 1.6:
            world.command("d", steering=0.0, speed=0.25, duration=1.5)  # d creeps 0.37 m towards a
            marks["d"], marks["steps"] = now, len(starts)
        return "d" in marks and (len(starts) > marks["steps"] or service.controller.state == "converged")

    _run_until(service, push_d_once_a_is_near)
    assert "d" in marks and len(starts) > marks["steps"], "a did not step again"
    assert starts[int(marks["steps"])] >= marks["d"] + 1.5  # its next step only once d stood still again


def test_a_continuous_car_stops_when_its_lidar_goes_quiet():
    """Continuous mode drives between scans on a keepalive: it must stop as a stepwise step does when
    the lidar faults or its last scan is older than safety.max_scan_age_s, not at the next plan."""
    loaded = loaded_with(controller={"mode": "continuous"})
    service, world, lidar, _ = sim_service(loaded)
    car = loaded.config.dry_run.car
    cruise = loaded.config.controller.step_speed
    lag = loaded.config.vehicle.time_constant

    async def main() -> float:
        task = asyncio.ensure_future(service.run(signals=False))
        loop = asyncio.get_running_loop()
        while not (service.controller.state == "moving" and loop.time() > 5.0):
            await asyncio.sleep(0.01)
        await asyncio.sleep(0.3)  # at cruise speed
        lidar.unplug(3.0)
        world.advance()
        x0, y0, _ = world.scene.pose(car)
        await asyncio.sleep(2.0)
        world.advance()
        x1, y1, _ = world.scene.pose(car)
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)
        return math.hypot(x1 - x0, y1 - y0)

    blind = virtual_time.run(main())
    assert blind <= cruise * (loaded.config.safety.max_scan_age_s + lag), f"drove {blind:.3f} m with no lidar"
