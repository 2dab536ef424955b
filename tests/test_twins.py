"""The twin of a ghost: the scene with the clutter under it taken away and a car standing there."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from carbot.sim.twins import TWIN, differing_samples, twin_scene
from carbot.world import A1M8, Scene

SENSOR = A1M8()


def scene(**objects) -> Scene:
    return Scene.from_dict({"room": {"size": [8.0, 6.0]}, "cars": [{"name": "me", "pose": [2.0, 3.0, 0.3]}],
                            **objects})


def scans(first: Scene, second: Scene, seed: int = 1):
    """Both scenes seen from "me" with the same noise draws."""
    return (SENSOR.revolution(first, "me", np.random.default_rng(seed)),
            SENSOR.revolution(second, "me", np.random.default_rng(seed)))


@settings(max_examples=30, deadline=None)
@given(x=st.floats(4.0, 7.0), y=st.floats(1.0, 5.0), yaw=st.floats(-np.pi, np.pi))
def test_a_box_of_a_cars_outline_is_the_twin_of_the_car_standing_there(x, y, yaw):
    with_box = scene(boxes=[{"centre": [x, y], "size": [0.45, 0.30], "yaw": yaw}])
    twin = twin_scene(with_box, np.array([x, y]), yaw)
    assert not twin.config.boxes
    assert differing_samples(*scans(with_box, twin), SENSOR) == 0


def test_a_box_larger_than_a_car_is_no_twin_of_a_car_at_its_centre():
    with_box = scene(boxes=[{"centre": [5.0, 3.0], "size": [0.9, 0.7], "yaw": 0.2}])
    twin = twin_scene(with_box, np.array([5.0, 3.0]), 0.2)
    assert not twin.config.boxes  # taken away, not hidden inside the car
    assert differing_samples(*scans(with_box, twin), SENSOR) > 0


def test_only_the_clutter_at_the_ghost_goes():
    legs = [{"centre": [5.0, 2.88], "radius": 0.07}, {"centre": [5.0, 3.12], "radius": 0.07}]
    far = [{"centre": [6.5, 1.0], "radius": 0.05}]
    with_legs = scene(posts=legs + far, boxes=[{"centre": [3.5, 5.0], "size": [0.6, 0.6]}])
    twin = twin_scene(with_legs, np.array([5.0, 3.0]), 0.0)
    assert [p.centre for p in twin.config.posts] == [(6.5, 1.0)]
    assert len(twin.config.boxes) == 1
    assert TWIN in twin.car_names


def test_no_twin_where_a_car_cannot_stand():
    crowded = scene(cars=[{"name": "me", "pose": [2.0, 3.0, 0.3]}, {"name": "other", "pose": [5.0, 3.0, 0.0]}])
    assert "overlaps car 'other'" in twin_scene(crowded, np.array([5.1, 3.0]), 0.0)
    assert "not inside the room" in twin_scene(crowded, np.array([7.9, 3.0]), 0.0)


def test_the_same_scan_differs_in_no_sample_and_a_moved_car_in_some():
    here = scene(cars=[{"name": "me", "pose": [2.0, 3.0, 0.3]}, {"name": "other", "pose": [5.0, 3.0, 0.0]}])
    moved = scene(cars=[{"name": "me", "pose": [2.0, 3.0, 0.3]}, {"name": "other", "pose": [5.1, 3.0, 0.0]}])
    assert differing_samples(*scans(here, here), SENSOR) == 0
    assert differing_samples(*scans(here, moved), SENSOR) > 0
