"""Ground truth for perception: relative positions, heading, visibility."""

import math

import numpy as np
import pytest

from carbot.world import A1M8, Scene, ground_truth, load_scene, visible_fraction


def scene_with(cars, **more):
    return Scene.from_dict({"room": {"size": [8.0, 4.0]},
                            "cars": [{"name": n, "pose": list(p)} for n, p in cars], **more})


def test_relative_positions_are_global_frame_differences():
    scene = load_scene("lab6x5")
    truth = ground_truth(scene, "a")
    np.testing.assert_allclose(truth.position, [3.0, 2.4])
    np.testing.assert_allclose(truth.neighbours["b"], [1.6 - 3.0, 1.2 - 2.4])
    np.testing.assert_allclose(truth.column, [5.5 - 3.0, 4.5 - 2.4])
    assert list(truth.neighbours) == ["b", "c", "d"]


def test_the_heading_is_wrapped():
    scene = scene_with([("a", (1.0, 2.0, 3 * math.pi / 2))])
    assert ground_truth(scene, "a").heading == pytest.approx(-math.pi / 2)


def test_a_car_in_plain_view_is_fully_visible():
    scene = scene_with([("a", (1.0, 2.0, 0.0)), ("b", (4.0, 2.0, 0.0))])
    assert ground_truth(scene, "a").visible == {"b": 1.0}


def test_a_car_behind_a_box_is_hidden():
    scene = scene_with([("a", (1.0, 2.0, 0.0)), ("b", (4.0, 2.0, 0.0))],
                       boxes=[{"centre": [2.5, 2.0], "size": [0.2, 1.0]}])
    truth = ground_truth(scene, "a")
    assert truth.visible["b"] == 0.0
    assert truth.visible_neighbours() == []


def test_a_car_half_behind_a_box_is_half_visible():
    # The box covers every ray to b's facing (west) side north of its centre line.
    scene = scene_with([("a", (1.0, 2.0, 0.0)), ("b", (4.0, 2.0, 0.0))],
                       boxes=[{"centre": [2.5, 2.5], "size": [0.2, 1.0]}])
    truth = ground_truth(scene, "a")
    assert truth.visible["b"] == pytest.approx(0.5, abs=0.01)
    assert truth.visible_neighbours(0.5) == ["b"]
    assert truth.visible_neighbours(0.6) == []


def test_a_car_hidden_by_another_car():
    scene = scene_with([("a", (1.0, 2.0, 0.0)), ("b", (3.0, 2.0, math.pi / 2)), ("c", (6.0, 2.0, 0.0))])
    assert ground_truth(scene, "a").visible == {"b": 1.0, "c": 0.0}


def test_the_columns_visibility():
    assert ground_truth(load_scene("lab6x5"), "a").column_visible == 1.0
    # b stands across the line from a to the column (centre (7.5, 3.5)) and hides it.
    scene = scene_with([("a", (1.0, 3.5, 0.0)), ("b", (5.0, 3.5, math.pi / 2))])
    assert ground_truth(scene, "a").column_visible == 0.0
    assert visible_fraction(scene, "b", scene.column) == 1.0


def test_hidden_cars_leave_no_points_where_they_stand():
    # Perception's contract: a car the truth calls hidden is not in the scan.
    scene = scene_with([("a", (1.0, 2.0, 0.0)), ("b", (3.0, 2.0, math.pi / 2)), ("c", (6.0, 2.0, 0.0))])
    scan = A1M8().revolution(scene, "a", np.random.default_rng(0))
    ahead = (np.minimum(scan.angle_deg, 360 - scan.angle_deg) < 3) & (scan.distance_mm > 0)
    assert np.all(scan.distance_mm[ahead] < 2200)  # b's west face at 1.85 m, c at 4.78 m never
