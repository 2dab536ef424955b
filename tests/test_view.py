import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from carbot.formation import CollisionError, Params, collision_weights, cost, kappa, view

P = Params()
coords = st.floats(min_value=-6.0, max_value=6.0, allow_nan=False)


def neighbour_sets(min_size=1, max_size=7):
    """Relative positions, all farther than r_d from the agent."""
    point = st.tuples(coords, coords).filter(lambda p: math.hypot(*p) > P.r_d + 1e-3)
    return st.lists(point, min_size=min_size, max_size=max_size).map(np.array)


@given(neighbour_sets(), st.randoms())
def test_view_does_not_depend_on_the_order_of_neighbours(rel, rnd):
    order = list(range(len(rel)))
    rnd.shuffle(order)
    assert np.allclose(view(rel, P), view(rel[order], P), atol=1e-12)


@given(neighbour_sets(), neighbour_sets())
def test_cost_is_zero_on_itself_and_never_negative(a, b):
    psi_a, psi_b = view(a, P), view(b, P)
    assert cost(psi_a, psi_a, P) == 0.0
    assert cost(psi_a, psi_b, P) >= 0.0
    assert math.isclose(cost(psi_a, psi_b, P), cost(psi_b, psi_a, P))


@given(neighbour_sets(), st.integers(min_value=-5, max_value=5))
def test_rotating_by_whole_bins_shifts_the_view_by_as_many_bins(rel, k):
    angle = k * P.bin_width
    rot = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    assert np.allclose(view(rel @ rot.T, P), np.roll(view(rel, P), k), atol=1e-9)


@pytest.mark.parametrize("kernel", ["paper", "convolved"])
def test_a_single_neighbour_peaks_at_its_bearing(kernel):
    params = Params(kernel=kernel)
    psi = view([[0.0, 2.0]], params)  # due north
    assert int(np.argmax(psi)) == params.bins // 4
    assert math.isclose(psi.max(), params.alpha)


def test_kernels_follow_their_formulas():
    r = np.array([0.5, 1.0, 3.0])
    paper, conv = Params(kernel="paper", beta=2.0, tau=0.3), Params(kernel="convolved", beta=2.0, tau=0.3)
    assert np.allclose(kappa(r, paper), 2.0 * r**2 + 0.3)
    assert np.allclose(1.0 / kappa(r, conv), 1.0 / (2.0 * r**2) + 0.3)


@given(st.floats(min_value=1e-6, max_value=1e6))
def test_convolved_peaks_are_never_narrower_than_tau_allows(r):
    assert kappa(r, P) <= 1.0 / P.tau


def test_convolved_peak_flattens_as_the_neighbour_comes_close():
    params = Params(r_d=0.01, r_s=0.02)
    near, far = view([[0.03, 0.0]], params), view([[3.0, 0.0]], params)
    assert np.ptp(near) / near.max() < 0.01   # nearly constant over the circle
    assert np.ptp(far) / far.max() > 0.9      # a real peak


def test_collision_weights_of_eq_6():
    params = Params(alpha=1.5, r_s=0.5, r_d=0.25)
    w = collision_weights([0.3, 0.5, 0.51, 4.0], params)
    assert np.allclose(w, [0.3 / 0.05, 0.5 / 0.25, 1.5, 1.5])


@given(st.floats(min_value=0.25, max_value=20.0, exclude_min=True))
def test_weights_are_finite_beyond_r_d_and_continuous_at_r_s_with_matching_alpha(r):
    params = Params(alpha=2.0, r_s=0.5, r_d=0.25)  # alpha = r_s / (r_s - r_d)
    w = collision_weights([r], params)[0]
    assert math.isfinite(w) and w >= params.alpha - 1e-12


@pytest.mark.parametrize("r", [0.25, 0.1, 0.0])
def test_a_neighbour_within_r_d_has_no_view(r):
    with pytest.raises(CollisionError):
        view([[r, 0.0]], P)


def test_no_neighbours_is_an_empty_view():
    assert not view(np.zeros((0, 2)), P).any()


def test_non_finite_neighbours_have_no_view():
    with pytest.raises(ValueError, match="finite"):
        view([[float("inf"), 0.0]], P)
