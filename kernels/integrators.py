"""Dormand-Prince 5(4) for the double pendulum, one step on scalars, vectorizable.

The step is written out on scalars so that a loop over structure-of-arrays lanes compiles to one
SIMD body (no branches: selects only, and the polynomial sin/cos of `trig`). It returns, besides
the new state and its accelerations, the squared RMS error norm. `simulate` uses it; the
flip-time and (since kernel 2.4.0) the variational lanes use Verner's 7(6) pair (`verner7`).
"""

import math

from numba import njit

from .dynamics import accelerations
from .jit import INLINE

# Butcher tableau (Dormand & Prince 1980).
A21 = 1 / 5
A31, A32 = 3 / 40, 9 / 40
A41, A42, A43 = 44 / 45, -56 / 15, 32 / 9
A51, A52, A53, A54 = 19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729
A61, A62, A63, A64, A65 = 9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656
B1, B3, B4, B5, B6 = 35 / 384, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84
# Error weights: 5th-order minus embedded 4th-order solution.
E1, E3, E4, E5, E6, E7 = (
    71 / 57600,
    -71 / 16695,
    71 / 1920,
    -17253 / 339200,
    22 / 525,
    -1 / 40,
)
# The step-size controller needs err**(-1/5); pow does not vectorize without SVML, so it uses
# err**(-1/4) from three square roots (err2 is the squared norm): a slightly bolder controller,
# tamed by the safety factor.
SAFETY = 0.9
FAC_MIN = 0.2
FAC_MAX = 5.0


@njit(**INLINE)
def scaled_error2(err, y0, y1, rtol, atol):
    """(err / (atol + rtol max(|y0|, |y1|)))^2: one component's share of the squared norm."""
    a0 = abs(y0)
    a1 = abs(y1)
    s = atol + rtol * (a0 if a0 > a1 else a1)
    e = err / s
    return e * e


@njit(**INLINE)
def dp5_step(p1, p2, q1, q2, f1, f2, h, rtol, atol, ca, cb, cc, cp, cq):
    """One DP5(4) step from (th1, th2, w1, w2) with accelerations (f1, f2) at the start (FSAL).

    Returns (th1, th2, w1, w2, f1, f2) at t + h and the squared RMS scaled error.
    """
    # Stage 2
    x1 = p1 + h * (A21 * q1)
    x2 = p2 + h * (A21 * q2)
    v1_2 = q1 + h * (A21 * f1)
    v2_2 = q2 + h * (A21 * f2)
    g1_2, g2_2 = accelerations(x1, x2, v1_2, v2_2, ca, cb, cc, cp, cq)
    # Stage 3
    x1 = p1 + h * (A31 * q1 + A32 * v1_2)
    x2 = p2 + h * (A31 * q2 + A32 * v2_2)
    v1_3 = q1 + h * (A31 * f1 + A32 * g1_2)
    v2_3 = q2 + h * (A31 * f2 + A32 * g2_2)
    g1_3, g2_3 = accelerations(x1, x2, v1_3, v2_3, ca, cb, cc, cp, cq)
    # Stage 4
    x1 = p1 + h * (A41 * q1 + A42 * v1_2 + A43 * v1_3)
    x2 = p2 + h * (A41 * q2 + A42 * v2_2 + A43 * v2_3)
    v1_4 = q1 + h * (A41 * f1 + A42 * g1_2 + A43 * g1_3)
    v2_4 = q2 + h * (A41 * f2 + A42 * g2_2 + A43 * g2_3)
    g1_4, g2_4 = accelerations(x1, x2, v1_4, v2_4, ca, cb, cc, cp, cq)
    # Stage 5
    x1 = p1 + h * (A51 * q1 + A52 * v1_2 + A53 * v1_3 + A54 * v1_4)
    x2 = p2 + h * (A51 * q2 + A52 * v2_2 + A53 * v2_3 + A54 * v2_4)
    v1_5 = q1 + h * (A51 * f1 + A52 * g1_2 + A53 * g1_3 + A54 * g1_4)
    v2_5 = q2 + h * (A51 * f2 + A52 * g2_2 + A53 * g2_3 + A54 * g2_4)
    g1_5, g2_5 = accelerations(x1, x2, v1_5, v2_5, ca, cb, cc, cp, cq)
    # Stage 6
    x1 = p1 + h * (A61 * q1 + A62 * v1_2 + A63 * v1_3 + A64 * v1_4 + A65 * v1_5)
    x2 = p2 + h * (A61 * q2 + A62 * v2_2 + A63 * v2_3 + A64 * v2_4 + A65 * v2_5)
    v1_6 = q1 + h * (A61 * f1 + A62 * g1_2 + A63 * g1_3 + A64 * g1_4 + A65 * g1_5)
    v2_6 = q2 + h * (A61 * f2 + A62 * g2_2 + A63 * g2_3 + A64 * g2_4 + A65 * g2_5)
    g1_6, g2_6 = accelerations(x1, x2, v1_6, v2_6, ca, cb, cc, cp, cq)
    # 5th-order solution; its derivative is stage 7 (first same as last)
    n1 = p1 + h * (B1 * q1 + B3 * v1_3 + B4 * v1_4 + B5 * v1_5 + B6 * v1_6)
    n2 = p2 + h * (B1 * q2 + B3 * v2_3 + B4 * v2_4 + B5 * v2_5 + B6 * v2_6)
    m1 = q1 + h * (B1 * f1 + B3 * g1_3 + B4 * g1_4 + B5 * g1_5 + B6 * g1_6)
    m2 = q2 + h * (B1 * f2 + B3 * g2_3 + B4 * g2_4 + B5 * g2_5 + B6 * g2_6)
    g1_7, g2_7 = accelerations(n1, n2, m1, m2, ca, cb, cc, cp, cq)

    e_p1 = h * (E1 * q1 + E3 * v1_3 + E4 * v1_4 + E5 * v1_5 + E6 * v1_6 + E7 * m1)
    e_p2 = h * (E1 * q2 + E3 * v2_3 + E4 * v2_4 + E5 * v2_5 + E6 * v2_6 + E7 * m2)
    e_q1 = h * (E1 * f1 + E3 * g1_3 + E4 * g1_4 + E5 * g1_5 + E6 * g1_6 + E7 * g1_7)
    e_q2 = h * (E1 * f2 + E3 * g2_3 + E4 * g2_4 + E5 * g2_5 + E6 * g2_6 + E7 * g2_7)
    err2 = 0.25 * (
        scaled_error2(e_p1, p1, n1, rtol, atol)
        + scaled_error2(e_p2, p2, n2, rtol, atol)
        + scaled_error2(e_q1, q1, m1, rtol, atol)
        + scaled_error2(e_q2, q2, m2, rtol, atol)
    )
    return n1, n2, m1, m2, g1_7, g2_7, err2


@njit(**INLINE)
def step_factor(err2):
    """Factor for the next step size from the squared error norm (NaN -> shrink)."""
    fac = SAFETY / math.sqrt(math.sqrt(math.sqrt(err2)))
    fac = FAC_MAX if fac > FAC_MAX else fac
    return fac if fac > FAC_MIN else FAC_MIN
