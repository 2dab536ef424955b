"""The daemon and the heading it tracks: when it drops it, and what a car that dropped it keeps clear of."""

import dataclasses

import numpy as np
import pytest
from daemon_helpers import loaded_with, sim_service

from carbot.daemon import controller as controller_module
from carbot.daemon.controller import HINT_OFF_SCANS
from carbot.perception.result import failed
from carbot.sensors.scan import Scan
from carbot.sim import virtual_time
from carbot.world import A1M8, Scene, ground_truth

SENSOR = A1M8()
LEG = (2.4, 2.5)  # a chair's leg 3 cm thick, 0.6 m in front of car a
ROOM = {"room": {"size": [6.0, 5.0]},
        "cars": [{"name": "a", "pose": [1.8, 2.5, 0.0]}, {"name": "b", "pose": [4.0, 1.0, 1.0]},
                 {"name": "c", "pose": [4.5, 3.5, 2.0]}, {"name": "d", "pose": [1.0, 4.0, -1.0]}]}


def _scan(scene: Scene, seed: int) -> Scan:
    raw = SENSOR.revolution(scene, "a", np.random.default_rng(seed))
    angle, distance = SENSOR.config.body_frame(raw.angle_deg, raw.distance_mm)
    return Scan(seed, 0.0, 0.156, angle, distance, raw.quality, [], len(angle))


def _controller_knowing_north(scene: Scene):
    service, _, _, _ = sim_service(loaded_with())
    controller = service.controller
    controller.tracker.heading, controller._driven_blind = ground_truth(scene, "a").heading, 0.0
    return controller


@pytest.mark.parametrize("off_scans, dropped", [(1, False), (HINT_OFF_SCANS - 1, False), (HINT_OFF_SCANS, True)])
def test_the_heading_is_dropped_when_the_walls_contradict_it_scan_after_scan_not_on_one_scan(
        monkeypatch, off_scans, dropped):
    # A box's face along a wall, misfitted as the wall in one scan, contradicts a right heading: the
    # car keeps it (and plans on by it with the next scan); a heading truly off is contradicted by
    # every scan that does not show the column, and is dropped.
    scene = Scene.from_dict(ROOM)
    real_perceive, hints = controller_module.perceive, []

    def perceive(*args, heading_hint=None, **kwargs):
        hints.append(heading_hint)
        if len(hints) <= off_scans:
            return failed("hint_off", 300)
        return real_perceive(*args, heading_hint=heading_hint, **kwargs)

    monkeypatch.setattr(controller_module, "perceive", perceive)
    controller = _controller_knowing_north(scene)

    async def plan():
        return [controller._plan(_scan(scene, seed)).seen for seed in range(off_scans + 1)]

    after = virtual_time.run(plan())[-1]
    assert None not in hints[:-1]
    assert (hints[-1] is None) == dropped  # dropped: the next scan tells north by the corners
    assert after.ok and controller.tracker.heading is not None  # this room's scans tell north alone


def _watch_looks(monkeypatch, hinted=lambda seen: seen) -> list:
    """No scan tells north by the corners alone (a look-alike in another corner); a perception with a
    heading hint goes through `hinted`. Returns the list each closer look's (seen, returns) goes to."""
    real_perceive, real_look_closer, looks = controller_module.perceive, controller_module.look_closer, []

    def perceive(*args, heading_hint=None, **kwargs):
        if heading_hint is None:
            return failed("walls_ambiguous", 300)
        return hinted(real_perceive(*args, heading_hint=heading_hint, **kwargs))

    def look_closer(seen, returns, car, state):
        looks.append((seen, returns))
        return real_look_closer(seen, returns, car, state)

    monkeypatch.setattr(controller_module, "perceive", perceive)
    monkeypatch.setattr(controller_module, "look_closer", look_closer)
    return looks


def test_looking_closer_in_the_dropped_headings_corner_keeps_clear_of_a_leg_the_scan_misses(monkeypatch):
    # Car a maps the leg while it knows north; then the walls contradict its heading (it is dropped),
    # no scan tells north, and it drives for a closer look at the column in the dropped heading's
    # corner. A scan that misses the thin leg must not make it free ground: the room map held it.
    with_leg = Scene.from_dict({**ROOM, "posts": [{"centre": list(LEG), "radius": 0.015}]})
    without = Scene.from_dict(ROOM)
    truth = ground_truth(with_leg, "a")
    looks = _watch_looks(monkeypatch)
    controller = _controller_knowing_north(with_leg)

    async def drive():
        for seed in range(4):
            assert controller._plan(_scan(with_leg, seed)).seen.ok
        controller.tracker.forget()  # as on `hint_off`
        controller._headless = controller_module.LOOK_AFTER
        controller.tracker.worth_a_look = lambda: truth.heading  # the corner measured like the column
        controller._plan(_scan(without, 10))

    virtual_time.run(drive())
    assert len(looks) == 1
    leg = np.asarray(LEG) - truth.position
    assert np.hypot(*(looks[0][1] - leg).T).min() < 0.04


def test_looking_closer_keeps_a_car_the_scan_misses(monkeypatch):
    # Car a has never told north and drives for a closer look; car b, seen in one scan, is missed by
    # the car detector in the next (its returns are there): it is still there, and planned around.
    scene = Scene.from_dict(ROOM)
    truth = ground_truth(scene, "a")
    b = np.asarray(scene.pose("b")[:2]) - truth.position

    def b_missed(seen):  # from the second look on
        return dataclasses.replace(seen, neighbours=tuple(n for n in seen.neighbours
                                                          if np.hypot(n.x - b[0], n.y - b[1]) > 0.3))

    looks = _watch_looks(monkeypatch, lambda seen: b_missed(seen) if looks else seen)
    service, _, _, _ = sim_service(loaded_with())
    controller = service.controller
    controller._headless = controller_module.LOOK_AFTER
    controller.tracker.worth_a_look = lambda: truth.heading

    async def two_looks():
        for seed in range(2):
            controller._plan(_scan(scene, seed))

    virtual_time.run(two_looks())
    assert len(looks) == 2
    for seen, _ in looks:
        planned = np.array([(n.x, n.y) for n in seen.neighbours]).reshape(-1, 2)
        assert np.hypot(*(planned - b).T).min() < 0.1
