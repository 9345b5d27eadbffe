import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from kernels.trig import sincos


@njit
def _sincos_many(x):
    s = np.empty_like(x)
    c = np.empty_like(x)
    for i in range(x.shape[0]):
        s[i], c[i] = sincos(x[i])
    return s, c


def test_matches_libm_to_a_few_ulp():
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.uniform(-8, 8, 20000), rng.uniform(-1e4, 1e4, 20000)])
    s, c = _sincos_many(x)
    # Absolute error relative to the magnitude 1 of the result: ~1 ulp kernels plus reduction.
    assert np.max(np.abs(s - np.sin(x))) < 4e-16
    assert np.max(np.abs(c - np.cos(x))) < 4e-16


def test_quadrant_boundaries():
    x = np.array([k * math.pi / 4 for k in range(-16, 17)])
    s, c = _sincos_many(x)
    np.testing.assert_allclose(s, np.sin(x), rtol=0, atol=1e-15)
    np.testing.assert_allclose(c, np.cos(x), rtol=0, atol=1e-15)


@settings(deadline=None)
@given(st.floats(min_value=-1e5, max_value=1e5, allow_nan=False))
def test_odd_and_even_bit_for_bit(x):
    s, c = _sincos_many(np.array([x, -x]))
    assert s[1] == -s[0]
    assert c[1] == c[0]
