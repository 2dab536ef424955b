"""A car that has dropped its heading and drives for a closer look at the column: what it keeps clear of."""

import numpy as np
from daemon_helpers import loaded_with, sim_service

from carbot.daemon import controller as controller_module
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


def test_looking_closer_in_the_dropped_headings_corner_keeps_clear_of_a_leg_the_scan_misses(monkeypatch):
    # Car a maps the leg while it knows north; then the walls contradict its heading (it is dropped),
    # no scan tells north, and it drives for a closer look at the column in the dropped heading's
    # corner. A scan that misses the thin leg must not make it free ground: the room map held it.
    with_leg = Scene.from_dict({**ROOM, "posts": [{"centre": list(LEG), "radius": 0.015}]})
    without = Scene.from_dict(ROOM)
    truth = ground_truth(with_leg, "a")
    real_perceive, planned = controller_module.perceive, []

    def perceive(*args, heading_hint=None, **kwargs):
        if heading_hint is None:  # by the corners alone: a look-alike in another corner, north not told
            return failed("walls_ambiguous", 300)
        return real_perceive(*args, heading_hint=heading_hint, **kwargs)

    def look_closer(seen, returns, car, state):
        planned.append(returns)
        return real_look_closer(seen, returns, car, state)

    real_look_closer = controller_module.look_closer
    monkeypatch.setattr(controller_module, "perceive", perceive)
    monkeypatch.setattr(controller_module, "look_closer", look_closer)
    service, _, _, _ = sim_service(loaded_with())
    controller = service.controller

    async def drive():
        controller.tracker.heading, controller._driven_blind = truth.heading, 0.0
        for seed in range(4):
            assert controller._plan(_scan(with_leg, seed)).seen.ok
        controller.tracker.forget()  # as on `hint_off`
        controller._headless = controller_module.LOOK_AFTER
        controller.tracker.worth_a_look = lambda: truth.heading  # the corner measured like the column
        controller._plan(_scan(without, 10))

    virtual_time.run(drive())
    assert len(planned) == 1
    leg = np.asarray(LEG) - truth.position
    assert np.hypot(*(planned[0] - leg).T).min() < 0.04
