import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from carbot.angles import wrap

angles = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)


@given(angles)
def test_wrapped_angles_stay_in_half_open_interval(a):
    w = wrap(a)
    assert -math.pi <= w < math.pi


@given(angles)
def test_wrapping_keeps_the_direction(a):
    w = wrap(a)
    assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-6)
    assert math.isclose(math.sin(w), math.sin(a), abs_tol=1e-6)


@given(st.floats(min_value=-1e-300, max_value=0.0, allow_nan=False))
def test_tiny_negative_angles_do_not_wrap_to_plus_pi(a):
    assert wrap(a) < math.pi


def test_arrays_wrap_elementwise():
    out = wrap(np.array([0.0, math.pi, -math.pi, 3 * math.pi, 7.0]))
    assert np.allclose(out, [0.0, -math.pi, -math.pi, -math.pi, 7.0 - 2 * math.pi])


@given(angles)
def test_a_float_wraps_exactly_as_an_array_of_it(a):
    assert wrap(a) == wrap(np.array([a]))[0]
