"""The room frame (carbot.perception.room): a car's own scan places it, the column seen or hidden."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from carbot.formation import placed
from carbot.perception import Perception, PerceptionConfig, Wall, perceive
from carbot.perception.room import RoomPose, from_room, locate, to_room
from carbot.world import A1M8, Scene

METRES = st.floats(-20.0, 20.0)
CONFIG = PerceptionConfig()


def _scan(scene, car):
    sensor = A1M8()
    raw = sensor.revolution(scene, car, np.random.default_rng(1))
    angle, distance = sensor.config.body_frame(raw.angle_deg, raw.distance_mm)
    return angle, distance, raw.quality


@given(x=METRES, y=METRES, heading=st.floats(-math.pi, math.pi),
       points=hnp.arrays(np.float64, st.tuples(st.integers(0, 8), st.just(2)), elements=METRES))
def test_room_and_relative_positions_round_trip(x, y, heading, points):
    pose = RoomPose(x, y, heading, "column")
    np.testing.assert_allclose(from_room(pose, to_room(pose, points)), points, atol=1e-9)


@pytest.mark.parametrize("car,pose", [("a", [2.0, 2.0, 0.3]), ("a", [4.2, 1.1, -2.5]), ("a", [0.9, 4.1, 1.9])])
def test_a_scan_places_the_car_where_it_stands_relative_to_the_column(car, pose):
    scene = Scene.from_dict({"room": {"size": [6.0, 5.0]}, "cars": [{"name": car, "pose": pose}]})
    seen = perceive(*_scan(scene, car), CONFIG)
    truth = np.array(pose[:2]) - scene.column_centre
    by_walls = locate(seen, CONFIG)
    assert by_walls is not None and by_walls.source == "walls"
    assert math.dist((by_walls.x, by_walls.y), truth) < 0.02
    # A wall not seen (another car along it): the column alone, a few centimetres off.
    by_column = locate(dataclasses.replace(seen, walls=tuple(w for w in seen.walls if w.side != "north")), CONFIG)
    assert by_column is not None and by_column.source == "column"
    assert math.dist((by_column.x, by_column.y), truth) < 0.10


def test_a_perception_without_heading_or_the_two_walls_places_nothing():
    assert locate(Perception("no_column"), CONFIG) is None
    west_only = Perception("ok", heading=0.0, walls=(Wall("west", 1.0, 50), Wall("north", 2.0, 50)))
    assert locate(west_only, CONFIG) is None
    placed_by_walls = dataclasses.replace(west_only, column=(1.0, 1.0), column_seen=False)
    assert locate(placed_by_walls, CONFIG) is None  # a column the walls put there says no more than they do


@given(shift=hnp.arrays(np.float64, 2, elements=st.floats(-5, 5)), order=st.permutations(range(3)))
def test_cars_in_their_places_see_their_places_where_they_stand(shift, order):
    formation = np.array([[0.0, 0.0], [1.5, 0.0], [1.5, 1.5], [0.0, 1.5]])
    cars = formation + shift
    others = cars[1:][list(order)]  # any order: the places are matched, not indexed
    out = placed(cars[0], others, formation[1:] - formation[0])
    np.testing.assert_allclose(out[0], cars[0], atol=1e-9)
    np.testing.assert_allclose(sorted(map(tuple, out[1:])), sorted(map(tuple, cars[1:])), atol=1e-9)
