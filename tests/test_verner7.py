"""Verner's 7(6) pair of the flip-time lanes: its coefficients, its order, its interpolant, its
energy drift."""

import math
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

import kernels
import kernels.dense_output as dense
import kernels.verner7 as v7
from kernels.dynamics import circle_accelerations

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


def test_the_nodes_are_the_published_values_rounded_once_and_the_rows_sums():
    # The chaos lanes take each stage's time from NODES (stages 2 to 10), its sum from ROWS.
    t = rk_lanes.exact("vern7")
    assert v7.NODES == tuple(float(t["c"][i]) for i in range(2, t["stages"] + 1))
    for i, row in zip(range(2, t["stages"] + 1), v7.ROWS, strict=True):
        assert math.isclose(sum(row), v7.NODES[i - 2], rel_tol=1e-14), i


def test_the_tableau_meets_its_order_conditions_and_no_higher():
    # Exact arithmetic on the published digits: rows sum to the nodes, both weight sets to 1,
    # every rooted tree up to order 7 (6 for the embedded weights), and order 8 fails.
    result = rk_lanes.check("vern7")
    assert result["b_order"] < 1e-30 and result["bhat_order"] < 1e-30
    assert result["doubles_minus_1"] == 0.0  # the weights' doubles sum to 1 to the last bit


def test_the_interpolant_constants_are_the_published_values_rounded_once():
    published = {f"_X{i}_{j}": v for (i, j), v in rk_lanes.VERN7_DENSE["a"].items()}
    in_module = {k for k in vars(dense) if k[:2] == "_X" and k[2].isdigit()}
    assert in_module == set(published)
    for name, value in published.items():
        assert getattr(dense, name) == float(Fraction(value)), name
    # _W{i}: stage i's weight polynomial, the coefficients of s^1 .. s^7 (0 where none is given)
    r = rk_lanes.VERN7_DENSE["r"]
    stages = {i for i, _ in r}
    weights = {k for k in vars(dense) if k[:2] == "_W" and k[2].isdigit()}
    assert weights == {f"_W{i}" for i in stages}
    for i in stages:
        expected = tuple(float(Fraction(r.get((i, k), "0"))) for k in range(1, 8))
        assert getattr(dense, f"_W{i}") == expected, i


def test_the_interpolant_meets_the_order_conditions_up_to_seven():
    # Exact arithmetic on the published digits: every tree up to order 6 holds to the digits'
    # rounding at every s checked; of order 7, 12 of 48 trees are off by up to 2.3e-7 in
    # Verner's published digits (both OrdinaryDiffEq.jl's and Geant4's copies), 200 times less
    # than order 8's 4e-5, so over the kernel's steps the error still falls as h^8 (below).
    result = rk_lanes.check_dense()
    assert all(result["orders"][p] < 1e-30 for p in range(1, 7))
    assert result["orders"][7] < 1e-6 < result["orders"][8]
    assert result["end_minus_b"] < 1e-30  # at s = 1 the weights are the step's


def _reference(state, t):
    sol = solve_ivp(
        _rhs(SEED.coefficients()), (0.0, t), state, method="DOP853", rtol=1e-13, atol=1e-15,
        dense_output=True,
    )  # fmt: skip
    return sol.sol


def test_one_step_and_its_interpolant_are_of_seventh_order():
    # On each arm's (cos, sin, omega), compared with theta from scipy at rtol 1e-13.
    p1, p2, q1, q2 = 1.9, 2.2, 0.3, -0.4
    co = SEED.coefficients()
    ya, yb = (math.cos(p1), math.sin(p1), q1), (math.cos(p2), math.sin(p2), q2)
    fa, fb = circle_accelerations(*ya, *yb, co)
    sol = _reference([p1, p2, q1, q2], 0.2)
    errors, mid_errors = [], []
    for h in (0.2, 0.1):
        na, nb, ga, gb, err2 = v7.vern7_step(ya, yb, fa, fb, h, 1e-9, 1e-9, co)
        got = [math.atan2(na[1], na[0]), math.atan2(nb[1], nb[0]), na[2], nb[2]]
        errors.append(np.max(np.abs(np.array(got) - sol(h))))
        assert abs(na[0] ** 2 + na[1] ** 2 - 1.0) < 1e-15  # back on the unit circle
        # The end's accelerations are those of the new state (the next step's first stage), to
        # the rounding of a separately compiled call (FMA contraction may differ by an ulp).
        np.testing.assert_allclose((ga, gb), circle_accelerations(*na, *nb, co), rtol=1e-14)
        # Verner's interpolant ends on the step's end before its projection onto the circle,
        # which is radial: at the step's angles (to the rounding of its weights, which reach
        # 1200 and cancel); in between its error is O(h^8) like the step's.
        polys = dense.vern7_dense(ya, yb, fa, fb, h, na, nb, ga, gb, co)
        c1, s1, c2, s2 = (dense.dense_value(c, 1.0) for c in polys)
        assert abs(math.atan2(s1, c1) - got[0]) < 1e-13
        assert abs(math.atan2(s2, c2) - got[1]) < 1e-13
        assert [dense.dense_value(c, 0.0) for c in polys] == [ya[0], ya[1], yb[0], yb[1]]
        mid_errors.append(
            max(abs(math.atan2(dense.dense_value(polys[2 * k + 1], s),
                               dense.dense_value(polys[2 * k], s)) - sol(s * h)[k])
                for s in (0.3, 0.5, 0.7) for k in (0, 1))
        )  # fmt: skip
    # Local error O(h^8): halving h divides it by about 2^8 = 256, the interpolant's too.
    assert 2**7 < errors[0] / errors[1] < 2**9.5
    assert 2**7 < mid_errors[0] / mid_errors[1] < 2**9.5
    # 3e-9 rad mid-step at the typical 0.1 s (kernel 2.1.0's quintic Hermite: 4e-7)
    assert mid_errors[1] < 1e-8


def test_energy_drift_at_the_loosest_default_tolerance_is_within_the_bar():
    # Starts that swing without flipping for 25 s (second rule, default tolerance 4e-9): the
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
