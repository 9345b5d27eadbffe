"""The chaos-indicator kernel: its Jacobian, its accuracy against scipy, symmetry, flip counts."""

from __future__ import annotations

import math

import numpy as np
import pytest
from chaos_reference import reference_set, tangent_by_complex_step
from hypothesis import given, settings
from hypothesis import strategies as st

import kernels
from kernels.variational import tangent_accelerations
from pipeline.metrics import REGULAR_MEGNO

SEED = kernels.Pendulum()
RODS = kernels.Pendulum(model="rod", g=1.0, length=1.0, length2=0.7, mass2=1.8)

finite = st.floats(-4.0, 4.0)


@settings(max_examples=60, deadline=None)
@given(st.tuples(*[finite] * 8), st.sampled_from([SEED, RODS]))
def test_the_tangent_is_the_exact_jacobian_along_delta(values, physics) -> None:
    # Against central differences (error O(eps^2)) and the complex step (exact to rounding).
    state, delta = np.array(values[:4]), np.array(values[4:])
    coeffs = physics.coefficients()
    *acc, k1, k2 = tangent_accelerations(*state, *delta, *coeffs)
    eps = 1e-6
    plus = tangent_accelerations(*(state + eps * delta), *delta, *coeffs)[:2]
    minus = tangent_accelerations(*(state - eps * delta), *delta, *coeffs)[:2]
    central = (np.array(plus) - np.array(minus)) / (2 * eps)
    scale = 1.0 + np.abs(central).max()
    np.testing.assert_allclose([k1, k2], central, atol=2e-6 * scale)
    (a1, a2), exact = tangent_by_complex_step(tuple(state), tuple(delta), coeffs)
    np.testing.assert_allclose(acc, [a1, a2], rtol=1e-12, atol=1e-12 * scale)
    np.testing.assert_allclose([k1, k2], exact, rtol=1e-10, atol=1e-11 * scale)


def _compare(starts: np.ndarray, t_max: float, physics: kernels.Pendulum) -> dict[str, float]:
    ref = reference_set(starts, physics.coefficients(), physics.time_scale(), t_max)
    lyap, megno, _ = kernels.chaos_indicators(starts[:, 0], starts[:, 1], physics, t_max=t_max)
    good = ref["converged"]
    lyap_err = np.abs(lyap - ref["lyapunov"]) / np.maximum(np.abs(ref["lyapunov"]), 0.1)
    megno_err = np.abs(megno - ref["megno"]) / np.maximum(np.abs(ref["megno"]), 1.0)
    chaotic = ~good & (ref["megno"] > REGULAR_MEGNO)
    return {
        "converged": float(good.mean()),
        "lyapunov": float(lyap_err[good].max()),
        "megno": float(megno_err[good].max()),
        "verdict": float(np.mean((megno < REGULAR_MEGNO) == (ref["megno"] < REGULAR_MEGNO))),
        "sea_mean": float(abs(lyap[chaotic].mean() / ref["lyapunov"][chaotic].mean() - 1))
        if chaotic.sum() >= 20
        else 0.0,
    }


def test_indicators_agree_with_scipy_dop853_on_the_variational_system() -> None:
    rng = np.random.default_rng(14)
    starts = rng.uniform(-math.pi, math.pi, (12, 2))
    result = _compare(starts, 8.0, SEED)
    assert result["converged"] >= 0.5, result  # most starts are well-conditioned over 8 s
    assert result["lyapunov"] <= 0.01, result
    assert result["megno"] <= 0.01, result
    assert result["verdict"] == 1.0, result


@pytest.mark.slow
@pytest.mark.parametrize(("physics", "t_max"), [(SEED, 25.0), (RODS, 40.0)], ids=["seed", "rods"])
def test_indicators_agree_with_scipy_on_hundreds_of_starts(physics, t_max) -> None:
    # Well-conditioned starts: lambda and <Y> within 1 %; every start: the same verdict on at
    # least 99 %; chaos-limited chaotic starts: the sea's mean exponent within 5 %.
    rng = np.random.default_rng(140)
    result = _compare(rng.uniform(-math.pi, math.pi, (300, 2)), t_max, physics)
    assert result["lyapunov"] <= 0.01, result
    assert result["megno"] <= 0.01, result
    assert result["verdict"] >= 0.99, result
    assert result["sea_mean"] <= 0.05, result


def test_regular_orbits_have_megno_near_two_or_below_and_the_sea_far_above() -> None:
    # A small oscillation (nearly isochronous: <Y> near 0), a bud start and two sea starts.
    lyap, megno, _ = kernels.chaos_indicators([0.1, 1.6, 2.0, 3.0], [0.1, 1.3, 2.5, 0.5])
    assert megno[0] < 0.5 and megno[1] < REGULAR_MEGNO, megno
    assert (megno[2:] > 10).all(), megno
    assert lyap[0] < 0.05 and lyap[1] < 0.3, lyap
    assert (lyap[2:] > 0.8).all(), lyap


def test_mirror_pairs_and_batches_give_identical_bits() -> None:
    rng = np.random.default_rng(3)
    a, b = rng.uniform(-math.pi, math.pi, (2, 150))
    both = kernels.chaos_indicators(np.r_[a, -a], np.r_[b, -b], t_max=4.0)
    mirrored = kernels.chaos_indicators(-a, -b, t_max=4.0)
    alone = kernels.chaos_indicators(a[:7], b[:7], t_max=4.0)
    for together, mirror, single in zip(both, mirrored, alone, strict=True):
        np.testing.assert_array_equal(together[:150], together[150:])
        np.testing.assert_array_equal(together[150:], mirror)
        np.testing.assert_array_equal(together[:7], single)


def _passes(angles: np.ndarray, flip_angle: float) -> np.ndarray:
    # Passes over the flip angle counted from a dense sampling of the trajectory.
    if flip_angle == math.pi:
        band = np.floor((angles + math.pi) / (2 * math.pi))
    else:
        band = np.trunc(angles / (2 * math.pi))
    return np.abs(np.diff(band, axis=-1)).sum(axis=-1)


@pytest.mark.parametrize(
    ("pendulum", "flip_angle"), [("second", math.pi), ("first", math.pi), ("either", 2 * math.pi)]
)
def test_flips_count_every_pass_over_the_top_of_a_dense_trajectory(pendulum, flip_angle) -> None:
    rng = np.random.default_rng(7)
    a, b = rng.uniform(-math.pi, math.pi, (2, 60))
    t_max = 4.0
    _, _, flips = kernels.chaos_indicators(
        a, b, t_max=t_max, pendulum=pendulum, flip_angle=flip_angle, rtol=1e-12, atol=1e-12
    )
    states = kernels.simulate(a, b, np.linspace(0, t_max, 40001), rtol=1e-12, atol=1e-12)
    first, second = _passes(states[..., 0], flip_angle), _passes(states[..., 1], flip_angle)
    expected = {"first": first, "second": second, "either": first + second}[pendulum]
    assert expected.max() >= 2  # the sample holds starts that pass several times
    assert np.mean(flips == expected) >= 0.95, np.c_[flips, expected][flips != expected]


def test_flips_agree_with_the_first_flip_time_and_the_island() -> None:
    rng = np.random.default_rng(8)
    a, b = rng.uniform(-math.pi, math.pi, (2, 400))
    _, _, flips = kernels.chaos_indicators(a, b, t_max=5.0)
    flip_time = kernels.flip_times(a, b, t_max=5.0)
    assert np.mean((flips > 0) == np.isfinite(flip_time)) >= 0.99
    assert (flips[kernels.never_flips(a, b)] == 0).all()


def test_bad_arguments_raise_naming_them() -> None:
    with pytest.raises(ValueError, match="renormalise"):
        kernels.chaos_indicators([1.0], [1.0], renormalise=0.0)
    with pytest.raises(ValueError, match="flip_angle"):
        kernels.chaos_indicators([1.0], [1.0], flip_angle=1.0)
    with pytest.raises(ValueError, match="pendulum"):
        kernels.chaos_indicators([1.0], [1.0], pendulum="third")
