"""Perception's accuracy on 100 random scenes, against the thresholds of issue 4.

The full figures over 1000 scans: `python tools/eval_perception.py`.
A threshold not met yet is a strict xfail that names the measured figure:
it turns into a failure the day it is met, so that the mark comes off.
"""

import numpy as np
import pytest

from carbot.sim.perception import evaluate
from carbot.world.generate import SENSING_CAR, random_scene

SCANS = 100


@pytest.fixture(scope="module")
def figures():
    return evaluate(SCANS)


def test_the_heading_is_within_a_degree_and_its_99th_percentile_within_three(figures):
    summary = figures.summary()
    assert summary["heading_median_deg"] <= 1.0
    assert summary["heading_p99_deg"] <= 3.0


def test_no_heading_when_the_column_is_hidden(figures):
    assert figures.hidden > 0
    assert figures.ok_while_hidden == 0


def test_the_corners_seen_empty_answer_some_column_hidden_scans_and_never_with_a_wrong_corner(figures):
    summary = figures.summary()
    assert summary["by_corners_answers"] > 0
    assert summary["by_corners_max_deg"] <= 3.0


@pytest.mark.xfail(strict=True, reason="not met yet: recall 0.953 over 1000 scans (tools/eval_perception.py)")
def test_recall_of_cars_within_6_m_and_half_visible(figures):
    assert figures.summary()["recall"] >= 0.98


@pytest.mark.xfail(strict=True, reason="not met yet: ghosts in 0.146 of ok scans over 1000 (boxes partly "
                                       "hidden, people's legs; docs/perception.md)")
def test_ghosts_in_at_most_one_scan_in_a_hundred(figures):
    assert figures.summary()["ghost_scan_rate"] <= 0.01


def test_neighbour_centres_within_5_cm(figures):
    assert figures.summary()["centre_error_median_m"] <= 0.05


def test_random_scenes_are_the_same_for_a_seed_and_hold_what_they_promise():
    for seed in range(20):
        scene = random_scene(seed)
        again = random_scene(seed)
        assert scene.config == again.config
        width, height = scene.room[2]
        assert 4.0 <= width <= 10.0 and 4.0 <= height <= 8.0
        others = [n for n in scene.car_names if n != SENSING_CAR]
        assert SENSING_CAR in scene.car_names and 1 <= len(others) <= 7
        np.testing.assert_allclose(scene.column_centre, [width - 0.5, height - 0.5])
