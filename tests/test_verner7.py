"""Verner's 7(6) pair of the flip-time lanes: its coefficients, its order, its energy drift."""

import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

import kernels
import kernels.verner7 as v7
from kernels.integrators import dense_angle

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import rk_lanes  # noqa: E402
from naive import _rhs  # noqa: E402

SEED = kernels.Pendulum()


def test_constants_are_the_published_values_rounded_once():
    t = rk_lanes.exact("vern7")
    published = {f"_A{i}_{j}": w for (i, j), w in t["a"].items() if w}
    published |= {f"_B{j}": w for j, w in t["b"].items() if w}
    for j in range(1, t["stages"] + 1):
        e = t["b"].get(j, Fraction(0)) - t["bhat"].get(j, Fraction(0))
        if e:
            published[f"_E{j}"] = e
    in_module = {k for k in vars(v7) if k[:2] in ("_A", "_B", "_E") and k[2].isdigit()}
    assert in_module == set(published)
    for name, value in published.items():
        assert getattr(v7, name) == float(value), name


def test_the_tableau_meets_its_order_conditions_and_no_higher():
    # Exact arithmetic on the published digits: rows sum to the nodes, both weight sets to 1,
    # every rooted tree up to order 7 (6 for the embedded weights), and order 8 fails.
    result = rk_lanes.check("vern7")
    assert result["b_order"] < 1e-30 and result["bhat_order"] < 1e-30
    assert result["doubles_minus_1"] == 0.0  # the weights' doubles sum to 1 to the last bit


def _reference(state, t):
    sol = solve_ivp(
        _rhs(SEED.coefficients()), (0.0, t), state, method="DOP853", rtol=1e-13, atol=1e-15,
        dense_output=True,
    )  # fmt: skip
    return sol.sol


def test_one_step_is_of_seventh_order_and_the_interpolant_of_sixth():
    p1, p2, q1, q2 = 1.9, 2.2, 0.3, -0.4
    f1, f2 = v7.accelerations(p1, p2, q1, q2, *SEED.coefficients())
    sol = _reference([p1, p2, q1, q2], 0.2)
    errors, mid_errors = [], []
    for h in (0.2, 0.1):
        n1, n2, m1, m2, g1, g2, err2 = v7.vern7_step(
            p1, p2, q1, q2, f1, f2, h, 1e-9, 1e-9, *SEED.coefficients()
        )
        errors.append(np.max(np.abs(np.array([n1, n2, m1, m2]) - sol(h))))
        # The end's accelerations are those of the new state (the next step's first stage), to
        # the rounding of a separately compiled call (FMA contraction may differ by an ulp).
        end = v7.accelerations(n1, n2, m1, m2, *SEED.coefficients())
        np.testing.assert_allclose((g1, g2), end, rtol=1e-14)
        # The interpolant (quintic Hermite) ends on the step's end; in between its error is
        # O(h^6), below the pair's order: 3e-5 rad at h = 0.2 s, 4e-7 rad at the typical 0.1 s.
        assert dense_angle(1.0, p2, n2, q2, m2, f2, g2, h) == n2
        mid_errors.append(abs(dense_angle(0.5, p2, n2, q2, m2, f2, g2, h) - sol(h / 2)[1]))
    # Local error O(h^8): halving h divides it by about 2^8 = 256; the interpolant's by 2^6.
    assert 2**7 < errors[0] / errors[1] < 2**9.5
    assert 2**5 < mid_errors[0] / mid_errors[1] < 2**7
    assert mid_errors[0] < 1e-4


def test_energy_drift_at_the_loosest_default_tolerance_is_within_the_bar():
    # Starts that swing without flipping for 25 s (second rule, default tolerance 2e-9): the
    # saved state near t = 25 s keeps the start's energy within 1e-6 m g l.
    rng = np.random.default_rng(5)
    a, b = rng.uniform(-2.2, 2.2, (2, 400))
    a, b = a[~kernels.never_flips(a, b)], b[~kernels.never_flips(a, b)]
    t, states = kernels.flip_times(a, b, SEED, t_max=25.0, with_states=True)
    kept = np.isinf(t)
    assert kept.sum() >= 20
    s = states[kept]
    assert np.all(s[:, 0] > 24.0)
    e0 = kernels.energy(a[kept], b[kept], 0.0, 0.0, SEED)
    e1 = kernels.energy(s[:, 2], s[:, 3], s[:, 4], s[:, 5], SEED)
    assert np.max(np.abs(e1 - e0)) <= 1e-6 * 1.0 * 9.81 * 1.0
