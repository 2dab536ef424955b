"""Furnished rooms: furniture drawn per seed, people who walk, open doors; the swarm's starts clear of it."""

import numpy as np
import pytest

from carbot.config import ConfigError
from carbot.fakes.hil import Clearances
from carbot.kinematics.geometry import convex_overlap, rectangle
from carbot.swarm.world import swarm_scene
from carbot.world import A1M8, Scene
from carbot.world.furniture import COLUMN_CLEAR, furnish


@pytest.mark.parametrize("seed", range(8))
def test_furniture_is_drawn_from_the_seed_apart_and_clear_of_the_column(seed):
    entries, outlines = furnish(10.0, 8.0, np.random.default_rng(seed))
    again, _ = furnish(10.0, 8.0, np.random.default_rng(seed))
    assert entries == again
    for i, a in enumerate(outlines):
        assert np.hypot(*(a - (9.5, 7.5)).T).min() >= COLUMN_CLEAR
        assert not any(convex_overlap(a, b) for b in outlines[i + 1:])
    Scene.from_dict({"room": {"size": [10.0, 8.0]}, **entries})  # a valid scene


@pytest.mark.parametrize("formation, room, cars", [("square4", "lab6x5", 4), ("wedge7", "room10x8", 7)])
def test_the_swarm_s_cars_start_clear_of_the_furniture(formation, room, cars):
    # Seeds 26 (square4) and 25 (wedge7) drew a car where a person starts walking.
    for seed in [*range(5), 25, 26]:
        scene = swarm_scene(room, cars, seed, "random")  # Scene checks cars against every solid
        assert len(scene.car_names) == cars
        for _, centre, radius in scene.legs():
            square = rectangle(centre, 2 * radius, 2 * radius, 0.0)
            assert not any(convex_overlap(scene.outline(name), square) for name in scene.car_names)


def test_kept_clutter_is_the_scene_file_s():
    scene = swarm_scene("room10x8", 7, 0, "keep")
    assert len(scene.config.boxes) == 3 and len(scene.config.chairs) == 2 and len(scene.config.posts) == 1
    assert swarm_scene("room10x8", 7, 0).config.boxes == []


def test_a_person_walks_to_and_fro_and_waits_for_a_car_in_the_way():
    scene = Scene.from_dict({"room": {"size": [6.0, 5.0]}, "people": [{"path": [[1.0, 1.0], [4.0, 1.0]], "speed": 0.5}],
                             "cars": [{"name": "a", "pose": [3.0, 3.0, 0.0]}]})
    start = np.mean([c for _, c, _ in scene.legs()], axis=0)
    scene.walk(2.0)
    np.testing.assert_allclose(np.mean([c for _, c, _ in scene.legs()], axis=0), start + (1.0, 0.0))
    scene.walk(5.0)  # 3.5 m along a 3 m path: on the way back
    np.testing.assert_allclose(np.mean([c for _, c, _ in scene.legs()], axis=0), (3.5, 1.0))
    scene.set_pose("a", (3.0, 1.0, 0.0))  # in the way
    before = scene.legs()
    scene.walk(0.1)
    assert all(np.allclose(a[1], b[1]) for a, b in zip(before, scene.legs()))


def test_an_open_door_lets_the_lidar_see_into_the_corridor_beyond():
    room = {"room": {"size": [6.0, 5.0]}, "cars": [{"name": "a", "pose": [3.0, 2.0, -np.pi / 2]}]}
    closed = A1M8().revolution(Scene.from_dict(room), "a", np.random.default_rng(0))
    opened = A1M8().revolution(Scene.from_dict({**room, "doors": [{"wall": "south", "at": 3.0, "depth": 1.5}]}),
                               "a", np.random.default_rng(0))
    ahead = lambda scan: np.median(scan.distance_mm[(np.abs(scan.angle_deg) < 3) & (scan.distance_mm > 0)])  # noqa: E731
    assert abs(ahead(closed) - 2000) < 100 and abs(ahead(opened) - 3500) < 150
    with pytest.raises(ConfigError):
        Scene.from_dict({**room, "doors": [{"wall": "south", "at": 0.2}]})


def test_a_car_in_an_open_doorway_touches_nothing_and_one_beside_it_touches_the_wall():
    room = {"room": {"size": [6.0, 5.0]}, "doors": [{"wall": "east", "at": 3.0, "width": 0.9, "depth": 1.5}]}
    for pose, touching in (((5.9, 3.0, 0.0), False), ((5.9, 1.5, 0.0), True), ((6.6, 3.0, 0.0), False)):
        scene = Scene.from_dict({**room, "cars": [{"name": "a", "pose": [3.0, 2.0, 0.0]}]})
        clearances = Clearances(scene, 0.0)
        scene.set_pose("a", pose)  # across the wall's line: in the door's gap, beside it, in the corridor
        clearances.update(1.0, ["a"])
        assert bool(clearances.contacts) == touching, pose
