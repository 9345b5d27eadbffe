import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import kernels

SEED = kernels.Pendulum(model="point", g=9.81, length=1.0, mass=1.0)
start = st.floats(min_value=-3.1, max_value=3.1)


@settings(max_examples=15, deadline=None)
@given(start, start, st.sampled_from(["point", "rod"]))
def test_energy_is_conserved_over_the_seed_horizon(th1, th2, model):
    physics = kernels.Pendulum(model=model)
    times = np.linspace(0.0, 25.0, 26)
    s = kernels.simulate([th1], [th2], times, physics)[0]
    h = kernels.energy(s[:, 0], s[:, 1], s[:, 2], s[:, 3], physics)
    # The bar: |dH| <= 1e-6 m g l over 25 s with the default settings.
    assert np.max(np.abs(h - h[0])) <= 1e-6 * 1.0 * 9.81 * 1.0


def test_starts_at_rest_and_matches_flip_time():
    a, b = np.array([1.9]), np.array([2.2])
    t_flip = kernels.flip_times(a, b, SEED)[0]
    assert 0 < t_flip < 25
    s = kernels.simulate(a, b, [0.0, t_flip], SEED)[0]
    np.testing.assert_array_equal(s[0], [1.9, 2.2, 0.0, 0.0])
    assert abs(s[1, 1]) == pytest.approx(math.pi, abs=1e-6)


def test_bad_times_are_rejected():
    with pytest.raises(ValueError, match="^times"):
        kernels.simulate([0.1], [0.1], [1.0, 0.5])
    with pytest.raises(ValueError, match="^times"):
        kernels.simulate([0.1], [0.1], [-1.0])
