"""Commands to pulse widths: the calibration, its limits, and config validation."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, strategies as st

from carbot.config import ConfigError, load
from carbot.drivers.calibration import (SteeringCalibration, ThrottleCalibration, slew, steering_pulse,
                                        throttle_pulse)

STEER = SteeringCalibration(centre_us=1480, left_us=1880, right_us=1000, max_angle=0.35)
THROTTLE = ThrottleCalibration(neutral_us=1500, forward_max_us=1700, reverse_max_us=1300,
                               speed_table=((1560, 0.2), (1700, 1.0), (1400, -0.6)))


def test_steering_follows_the_calibration():
    assert steering_pulse(STEER, 0.0) == 1480
    assert steering_pulse(STEER, 0.35) == 1880
    assert steering_pulse(STEER, -0.35) == 1000
    assert steering_pulse(STEER, 0.175) == 1680   # halfway to the left
    assert steering_pulse(STEER, -0.175) == 1240  # halfway to the right
    assert steering_pulse(STEER, 9.0) == 1880 and steering_pulse(STEER, -math.inf) == 1000
    assert steering_pulse(STEER, math.nan) == 1480


def test_throttle_follows_the_speed_table():
    assert throttle_pulse(THROTTLE, 0.0) == 1500
    assert throttle_pulse(THROTTLE, 0.1) == 1530
    assert throttle_pulse(THROTTLE, 0.6) == 1630
    assert throttle_pulse(THROTTLE, 1.0) == 1700
    assert throttle_pulse(THROTTLE, 5.0) == 1700
    assert throttle_pulse(THROTTLE, -0.3) == 1450
    assert throttle_pulse(THROTTLE, -5.0) == 1400  # the table ends there, before reverse_max_us
    assert throttle_pulse(THROTTLE, math.nan) == 1500


def test_an_inverted_esc_maps_forward_below_neutral():
    inverted = ThrottleCalibration(neutral_us=1500, forward_max_us=1200, reverse_max_us=1800,
                                   speed_table=((1200, 1.5), (1700, -0.5)))
    assert throttle_pulse(inverted, 1.5) == 1200
    assert throttle_pulse(inverted, 0.75) == 1350
    assert throttle_pulse(inverted, -0.25) == 1600
    assert inverted.is_forward(1300) and inverted.is_reverse(1600)


@given(st.floats(allow_nan=True, allow_infinity=True))
def test_pulses_never_leave_the_calibrated_limits(value):
    assert 1000 <= steering_pulse(STEER, value) <= 1880
    assert 1300 <= throttle_pulse(THROTTLE, value) <= 1700


@given(st.integers(500, 2500), st.integers(500, 2500), st.floats(0, 1e5), st.floats(0, 1))
def test_slew_moves_towards_the_target_by_at_most_rate_dt(current, target, rate, dt):
    moved = slew(current, target, rate, dt)
    assert abs(moved - current) <= rate * dt + 0.5
    assert min(current, target) <= moved <= max(current, target)


@pytest.mark.parametrize("data, message", [
    ({"left_us": 1400}, "opposite sides"),
    ({"centre_us": 3000}, "<= 2500"),
])
def test_bad_steering_config(data, message):
    with pytest.raises(ConfigError, match=message):
        load(SteeringCalibration, data, "car.yaml", "steering")


@pytest.mark.parametrize("data, message", [
    ({"reverse_max_us": 1600}, "opposite sides"),
    ({"speed_table": [[1600, 0.5], [1650, 0.4]]}, "grow"),
    ({"speed_table": [[1800, 0.5]]}, "not within"),
    ({"speed_table": [[1600, -0.5]]}, "wrong side"),
    ({"reverse": "sometimes"}, "one of"),
])
def test_bad_throttle_config(data, message):
    with pytest.raises(ConfigError, match=message):
        load(ThrottleCalibration, data, "car.yaml", "throttle")
