import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

import kernels
from kernels.dynamics import Pendulum, accelerations

angle = st.floats(min_value=-4.0, max_value=4.0)
rate = st.floats(min_value=-20.0, max_value=20.0)


@njit
def _acc(th1, th2, w1, w2, c):
    return accelerations(th1, th2, w1, w2, c[0], c[1], c[2], c[3], c[4])


def test_point_and_rod_coefficients():
    m, ln, g = 2.0, 0.5, 9.81
    assert Pendulum("point", g, ln, m).coefficients() == pytest.approx(
        (2 * m * ln**2, m * ln**2, m * ln**2, 2 * m * g * ln, m * g * ln)
    )
    # Uniform rods: a = l/2, I = m l^2 / 12.
    assert Pendulum("rod", g, ln, m).coefficients() == pytest.approx(
        (4 * m * ln**2 / 3, m * ln**2 / 2, m * ln**2 / 3, 1.5 * m * g * ln, 0.5 * m * g * ln)
    )


@settings(max_examples=200, deadline=None)
@given(angle, angle, rate, rate)
def test_equal_point_masses_match_the_closed_form(th1, th2, w1, w2):
    # PHYSICS.md's corrected accelerations for m1 = m2, l1 = l2 (the seed's printed ones are wrong).
    g, ln = 9.81, 1.3
    d = th1 - th2
    den = ln * (3 - math.cos(2 * d))
    a1 = (
        -3 * g * math.sin(th1)
        - g * math.sin(th1 - 2 * th2)
        - 2 * math.sin(d) * (w2**2 * ln + w1**2 * ln * math.cos(d))
    ) / den
    a2 = 2 * math.sin(d) * (2 * w1**2 * ln + 2 * g * math.cos(th1) + w2**2 * ln * math.cos(d)) / den
    got = _acc(th1, th2, w1, w2, np.array(Pendulum("point", g, ln, 0.7).coefficients()))
    assert got == pytest.approx((a1, a2), rel=1e-12, abs=1e-11)


@settings(max_examples=200, deadline=None)
@given(angle, angle, rate, rate, st.sampled_from(["point", "rod"]))
def test_accelerations_solve_the_euler_lagrange_system(th1, th2, w1, w2, model):
    c = Pendulum(model, 9.81, 1.0, 1.0, length2=0.6, mass2=1.7).coefficients()
    big_a, big_b, big_c, big_p, big_q = c
    d = th1 - th2
    lhs = np.array([[big_a, big_b * math.cos(d)], [big_b * math.cos(d), big_c]])
    rhs = np.array(
        [
            -big_b * math.sin(d) * w2**2 - big_p * math.sin(th1),
            big_b * math.sin(d) * w1**2 - big_q * math.sin(th2),
        ]
    )
    expected = np.linalg.solve(lhs, rhs)
    assert _acc(th1, th2, w1, w2, np.array(c)) == pytest.approx(expected, rel=1e-10, abs=1e-10)


def test_energy_at_rest_is_potential():
    h = kernels.energy(np.array([0.0, math.pi]), np.array([0.0, math.pi]))
    np.testing.assert_allclose(h, [-3 * 9.81, 3 * 9.81])


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"model": "stick"}, "model"),
        ({"g": 0.0}, "g"),
        ({"length": -1.0}, "length"),
        ({"mass": float("nan")}, "mass"),
        ({"mass2": 0.0}, "mass2"),
        ({"length2": "1"}, "length2"),
        ({"g": True}, "g"),
    ],
)
def test_bad_physics_names_the_argument(kwargs, field):
    with pytest.raises(ValueError, match=f"^{field}:"):
        Pendulum(**kwargs)


def test_pendulum_is_a_frozen_value():
    physics = Pendulum(length2=1.0)
    with pytest.raises(AttributeError):
        physics.g = 1.0  # type: ignore[misc]
    # Equal arms written out or left implicit are the same pendulum to the kernels.
    assert physics.coefficients() == Pendulum().coefficients()
    assert physics.arm2 == (1.0, 1.0)
