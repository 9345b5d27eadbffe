"""Branch-free sin/cos that LLVM can vectorize.

llvmlite's pip wheels ship no SVML, so `math.sin` in a lane loop stays a scalar libm call and
blocks vectorization of the whole step. These use Cody-Waite reduction by pi/2 and fdlibm's
minimax kernels (|error| about 1 ulp on |x| < 2**20), with the quadrant chosen by selects.
Both are exactly odd/even (sin(-x) == -sin(x) bit for bit), which the mirror-symmetry test of
the flip map relies on (tests/test_flips.py::test_mirror_symmetry_is_bit_exact).
"""

import numpy as np
from numba import njit

from .jit import INLINE

_INV_PIO2 = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e00  # first 33 bits of pi/2
_PIO2_2 = 6.07710050630396597660e-11  # next 33 bits
_PIO2_3 = 2.02226624871116645580e-21  # next 33 bits
# Adding and subtracting 1.5 * 2**52 rounds a double to the nearest integer (ties to even,
# symmetric about 0) without a libm call.
_ROUND = 6755399441055744.0

_S1 = -1.66666666666666324348e-01
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10

_C1 = 4.16666666666666019037e-02
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11


@njit(**INLINE)
def sincos(x):
    """(sin x, cos x) for |x| < 2**20 rad, vectorizable."""
    n = (x * _INV_PIO2 + _ROUND) - _ROUND
    r = ((x - n * _PIO2_1) - n * _PIO2_2) - n * _PIO2_3
    z = r * r
    s = r + r * z * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    c = 1.0 - 0.5 * z + z * z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
    # The quadrant n mod 4, exactly, from the double n itself: an int64 conversion has no vector
    # instruction before AVX-512DQ, so LLVM took it lane by lane (docs/explanation/trig-free.md,
    # `sincos6f`: the same results to the bit, 1.04-1.28x faster lanes on an AVX2 EPYC).
    m = n - 4.0 * np.floor(n * 0.25)
    odd = (m == 1.0) | (m == 3.0)
    sv = c if odd else s
    cv = s if odd else c
    neg_sin = m >= 2.0
    neg_cos = (m == 1.0) | (m == 2.0)
    return (-sv if neg_sin else sv), (-cv if neg_cos else cv)
