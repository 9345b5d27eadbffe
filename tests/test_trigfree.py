"""The trig-free lanes against the theta lanes they replaced (kernel 2.2.0, git revision
8003618), and the cheaper sincos of scripts/sincos_lanes.py (issue 21, item 3).

The comparison compiles the baseline's lanes (minutes on a cold cache), so it is slow:
pytest -m slow tests/test_trigfree.py
"""

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import kernels

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))

import sincos_lanes  # noqa: E402

SEED = kernels.Pendulum()
ROD = kernels.Pendulum(model="rod", g=1.0, length=1.0)


def _starts(physics, pendulum, n, seed):
    rng = np.random.default_rng(seed)
    a, b = rng.uniform(-math.pi, math.pi, (2, 4 * n))
    keep = ~kernels.never_flips(a, b, physics, pendulum=pendulum)
    return a[keep][:n], b[keep][:n]


def _agreement(got, ref):
    same = np.isinf(got) == np.isinf(ref)
    close = np.isinf(ref) | (np.abs(np.where(np.isinf(got), 0.0, got) - ref) < 0.01)
    return np.mean(same & close)


@pytest.mark.parametrize("terms", [3, 4, 5])
def test_the_cheaper_sincos_coefficients_are_the_fits_with_their_stated_errors(terms):
    bound = {3: (1.8e-9, 9.6e-11), 4: (2.4e-12, 1e-13), 5: (2.3e-15, 2.2e-16)}[terms]
    for kind, table, worst in (("sin", sincos_lanes.SIN, bound[0]), ("cos", sincos_lanes.COS,
                                                                       bound[1])):  # fmt: skip
        coefficients, error = sincos_lanes.fit(kind, terms)
        np.testing.assert_allclose(coefficients, table[terms], rtol=1e-9)
        assert error <= worst, (kind, terms, error)


def test_a_cheaper_sincos_is_exactly_odd_and_even_and_within_its_error(tmp_path):
    # Mirror symmetry of the lanes rests on sin(-x) == -sin(x) and cos(-x) == cos(x) bit for bit.
    trig = sincos_lanes.lanes_with_sincos(4, tmp_path).trig
    x = np.random.default_rng(0).uniform(-40.0, 40.0, 2000)
    for v in x:
        s, c = trig.sincos(v)
        sm, cm = trig.sincos(-v)
        assert (sm, cm) == (-s, c)
        assert abs(s - math.sin(v)) < 3e-12 and abs(c - math.cos(v)) < 3e-12


@pytest.mark.slow
@pytest.mark.parametrize(
    ("physics", "kw"),
    [
        (SEED, dict(pendulum="second")),
        (SEED, dict(pendulum="second", flip_angle=2 * math.pi)),
        (ROD, dict(pendulum="either", t_max=100.0)),
    ],
)
def test_trigfree_lanes_agree_with_the_theta_lanes_at_a_tight_tolerance(physics, kw, tmp_path):
    # At 1e-11 both integrate far below the 0.01 s bar; what differs is chaos-limited starts
    # (about 1 % of random starts for these rules, PHYSICS.md).
    try:
        baseline = sincos_lanes.lanes_at(sincos_lanes.BASELINE, tmp_path)
    except subprocess.CalledProcessError:
        pytest.skip(f"no git history with {sincos_lanes.BASELINE} here")
    a, b = _starts(physics, kw["pendulum"], 300, 7)
    got = kernels.flip_times(a, b, physics, rtol=1e-11, atol=1e-11, **kw)
    ref = baseline.flip_times(a, b, baseline.Pendulum(**vars(physics)), rtol=1e-11, atol=1e-11,
                              **kw)  # fmt: skip
    assert _agreement(got, ref) >= 0.97
    assert np.isfinite(got).sum() > 100  # enough flips for the comparison to mean something
