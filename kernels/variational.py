"""The variational equations of the double pendulum and one DP5(4) step of them, on scalars.

A tangent vector delta = (d1, d2, e1, e2) (angle and rate perturbations, rad and rad/s) moves
with the exact Jacobian of the equations of motion: d' = e, e' = J_theta d + J_omega e. The
Jacobian is never formed: `tangent_accelerations` differentiates the acceleration formula of
`dynamics.accelerations` along delta (derived in the comments below; tests/test_chaos.py checks
it against central finite differences and complex-step derivatives), on the pieces of the same
body (`dynamics.equation_terms`), so the two cannot drift apart.

Tangent norms and dot products weigh the rates by tau^2 (tau = `Pendulum.time_scale`), so the
four components share one unit (rad): |delta|^2 = d1^2 + d2^2 + tau^2 (e1^2 + e2^2).

Beside the state and the tangent, the step carries MEGNO's two quadratures (Cincotta & Simo
2000): u' = t g and w' = 2 u / t, with g = (delta' . delta) / |delta|^2, so that
Y(t) = 2 u / t and <Y>(t) = w / t. g does not change when delta is rescaled, so the Benettin
renormalisation of delta leaves both untouched. The error norm covers state and tangent; the
quadratures follow at the accuracy of their integrands.
"""

import math

from numba import njit

from .dynamics import equation_terms
from .integrators import (  # Dormand & Prince (1980), the tableau `simulate` steps with
    A21,
    A31,
    A32,
    A41,
    A42,
    A43,
    A51,
    A52,
    A53,
    A54,
    A61,
    A62,
    A63,
    A64,
    A65,
    B1,
    B3,
    B4,
    B5,
    B6,
    E1,
    E3,
    E4,
    E5,
    E6,
    E7,
    scaled_error2,
)
from .jit import INLINE

_C2, _C3, _C4, _C5 = 1 / 5, 3 / 10, 4 / 5, 8 / 9


@njit(**INLINE)
def tangent_accelerations(th1, th2, w1, w2, d1, d2, e1, e2, big_a, big_b, big_c, big_p, big_q):
    """(th1'', th2'') in rad/s^2 and their derivatives along the tangent (d1, d2, e1, e2)."""
    s1, c1, s2, c2, sd, cd, bc, rhs1, rhs2, inv_det, acc1, acc2 = equation_terms(
        th1, th2, w1, w2, big_a, big_b, big_c, big_p, big_q
    )
    # Along delta, with dD = d1 - d2: d(sin D) = cos D dD, d(B cos D) = -B sin D dD,
    # d(det) = -2 B cos D d(B cos D); rhs and numerators by the product rule; then
    # d(acc) = (d(num) - acc d(det)) / det.
    dd = d1 - d2
    dbc = -big_b * sd * dd
    ddet = -2.0 * bc * dbc
    drhs1 = -big_b * (cd * dd * w2 * w2 + 2.0 * sd * w2 * e2) - big_p * c1 * d1
    drhs2 = big_b * (cd * dd * w1 * w1 + 2.0 * sd * w1 * e1) - big_q * c2 * d2
    dnum1 = big_c * drhs1 - dbc * rhs2 - bc * drhs2
    dnum2 = big_a * drhs2 - dbc * rhs1 - bc * drhs1
    return acc1, acc2, (dnum1 - acc1 * ddet) * inv_det, (dnum2 - acc2 * ddet) * inv_det


@njit(**INLINE)
def growth_rate(d1, d2, e1, e2, f1, f2, tau2):
    """g = (delta' . delta) / |delta|^2 in 1/s, with delta' = (e1, e2, f1, f2)."""
    dot = d1 * e1 + d2 * e2 + tau2 * (e1 * f1 + e2 * f2)
    norm2 = d1 * d1 + d2 * d2 + tau2 * (e1 * e1 + e2 * e2)
    return dot / norm2


@njit(**INLINE)
def _rates(t, x1, x2, v1, v2, y1, y2, z1, z2, u, tau2, ca, cb, cc, cp, cq):
    # The derivatives of (th, w, d, e, u, w_megno) at one stage (th' = v and d' = z are implied).
    g1, g2, k1, k2 = tangent_accelerations(x1, x2, v1, v2, y1, y2, z1, z2, ca, cb, cc, cp, cq)
    du = t * growth_rate(y1, y2, z1, z2, k1, k2, tau2)
    dw = 2.0 * u / t if t > 0.0 else 0.0
    return g1, g2, k1, k2, du, dw


@njit(**INLINE)
def variational_step(
    t, p1, p2, q1, q2, f1, f2, d1, d2, e1, e2, k1, k2, u, w, h, rtol, atol, tau2,
    ca, cb, cc, cp, cq,
):  # fmt: skip
    """One DP5(4) step of state, tangent and MEGNO quadratures from time t (s), branch-free.

    (f1, f2) and (k1, k2): accelerations of the state and the tangent at the start (FSAL).
    Returns the new (th1, th2, w1, w2, f1, f2, d1, d2, e1, e2, k1, k2, u, w) and the squared
    RMS scaled error of the eight state and tangent components.
    """
    du1 = t * growth_rate(d1, d2, e1, e2, k1, k2, tau2)
    dw1 = 2.0 * u / t if t > 0.0 else 0.0
    # Stage 2
    h1 = h * A21
    g1_2, g2_2, k1_2, k2_2, du2, dw2 = _rates(
        t + _C2 * h, p1 + h1 * q1, p2 + h1 * q2, q1 + h1 * f1, q2 + h1 * f2,
        d1 + h1 * e1, d2 + h1 * e2, e1 + h1 * k1, e2 + h1 * k2, u + h1 * du1,
        tau2, ca, cb, cc, cp, cq,
    )  # fmt: skip
    v1_2, v2_2, z1_2, z2_2 = q1 + h1 * f1, q2 + h1 * f2, e1 + h1 * k1, e2 + h1 * k2
    # Stage 3
    v1_3 = q1 + h * (A31 * f1 + A32 * g1_2)
    v2_3 = q2 + h * (A31 * f2 + A32 * g2_2)
    z1_3 = e1 + h * (A31 * k1 + A32 * k1_2)
    z2_3 = e2 + h * (A31 * k2 + A32 * k2_2)
    g1_3, g2_3, k1_3, k2_3, du3, dw3 = _rates(
        t + _C3 * h,
        p1 + h * (A31 * q1 + A32 * v1_2), p2 + h * (A31 * q2 + A32 * v2_2), v1_3, v2_3,
        d1 + h * (A31 * e1 + A32 * z1_2), d2 + h * (A31 * e2 + A32 * z2_2), z1_3, z2_3,
        u + h * (A31 * du1 + A32 * du2), tau2, ca, cb, cc, cp, cq,
    )  # fmt: skip
    # Stage 4
    v1_4 = q1 + h * (A41 * f1 + A42 * g1_2 + A43 * g1_3)
    v2_4 = q2 + h * (A41 * f2 + A42 * g2_2 + A43 * g2_3)
    z1_4 = e1 + h * (A41 * k1 + A42 * k1_2 + A43 * k1_3)
    z2_4 = e2 + h * (A41 * k2 + A42 * k2_2 + A43 * k2_3)
    g1_4, g2_4, k1_4, k2_4, du4, dw4 = _rates(
        t + _C4 * h,
        p1 + h * (A41 * q1 + A42 * v1_2 + A43 * v1_3),
        p2 + h * (A41 * q2 + A42 * v2_2 + A43 * v2_3), v1_4, v2_4,
        d1 + h * (A41 * e1 + A42 * z1_2 + A43 * z1_3),
        d2 + h * (A41 * e2 + A42 * z2_2 + A43 * z2_3), z1_4, z2_4,
        u + h * (A41 * du1 + A42 * du2 + A43 * du3), tau2, ca, cb, cc, cp, cq,
    )  # fmt: skip
    # Stage 5
    v1_5 = q1 + h * (A51 * f1 + A52 * g1_2 + A53 * g1_3 + A54 * g1_4)
    v2_5 = q2 + h * (A51 * f2 + A52 * g2_2 + A53 * g2_3 + A54 * g2_4)
    z1_5 = e1 + h * (A51 * k1 + A52 * k1_2 + A53 * k1_3 + A54 * k1_4)
    z2_5 = e2 + h * (A51 * k2 + A52 * k2_2 + A53 * k2_3 + A54 * k2_4)
    g1_5, g2_5, k1_5, k2_5, du5, dw5 = _rates(
        t + _C5 * h,
        p1 + h * (A51 * q1 + A52 * v1_2 + A53 * v1_3 + A54 * v1_4),
        p2 + h * (A51 * q2 + A52 * v2_2 + A53 * v2_3 + A54 * v2_4), v1_5, v2_5,
        d1 + h * (A51 * e1 + A52 * z1_2 + A53 * z1_3 + A54 * z1_4),
        d2 + h * (A51 * e2 + A52 * z2_2 + A53 * z2_3 + A54 * z2_4), z1_5, z2_5,
        u + h * (A51 * du1 + A52 * du2 + A53 * du3 + A54 * du4),
        tau2, ca, cb, cc, cp, cq,
    )  # fmt: skip
    # Stage 6
    v1_6 = q1 + h * (A61 * f1 + A62 * g1_2 + A63 * g1_3 + A64 * g1_4 + A65 * g1_5)
    v2_6 = q2 + h * (A61 * f2 + A62 * g2_2 + A63 * g2_3 + A64 * g2_4 + A65 * g2_5)
    z1_6 = e1 + h * (A61 * k1 + A62 * k1_2 + A63 * k1_3 + A64 * k1_4 + A65 * k1_5)
    z2_6 = e2 + h * (A61 * k2 + A62 * k2_2 + A63 * k2_3 + A64 * k2_4 + A65 * k2_5)
    g1_6, g2_6, k1_6, k2_6, du6, dw6 = _rates(
        t + h,
        p1 + h * (A61 * q1 + A62 * v1_2 + A63 * v1_3 + A64 * v1_4 + A65 * v1_5),
        p2 + h * (A61 * q2 + A62 * v2_2 + A63 * v2_3 + A64 * v2_4 + A65 * v2_5), v1_6, v2_6,
        d1 + h * (A61 * e1 + A62 * z1_2 + A63 * z1_3 + A64 * z1_4 + A65 * z1_5),
        d2 + h * (A61 * e2 + A62 * z2_2 + A63 * z2_3 + A64 * z2_4 + A65 * z2_5), z1_6, z2_6,
        u + h * (A61 * du1 + A62 * du2 + A63 * du3 + A64 * du4 + A65 * du5),
        tau2, ca, cb, cc, cp, cq,
    )  # fmt: skip
    # 5th-order solution; its derivative is stage 7 (first same as last)
    n1 = p1 + h * (B1 * q1 + B3 * v1_3 + B4 * v1_4 + B5 * v1_5 + B6 * v1_6)
    n2 = p2 + h * (B1 * q2 + B3 * v2_3 + B4 * v2_4 + B5 * v2_5 + B6 * v2_6)
    m1 = q1 + h * (B1 * f1 + B3 * g1_3 + B4 * g1_4 + B5 * g1_5 + B6 * g1_6)
    m2 = q2 + h * (B1 * f2 + B3 * g2_3 + B4 * g2_4 + B5 * g2_5 + B6 * g2_6)
    c1 = d1 + h * (B1 * e1 + B3 * z1_3 + B4 * z1_4 + B5 * z1_5 + B6 * z1_6)
    c2 = d2 + h * (B1 * e2 + B3 * z2_3 + B4 * z2_4 + B5 * z2_5 + B6 * z2_6)
    y1 = e1 + h * (B1 * k1 + B3 * k1_3 + B4 * k1_4 + B5 * k1_5 + B6 * k1_6)
    y2 = e2 + h * (B1 * k2 + B3 * k2_3 + B4 * k2_4 + B5 * k2_5 + B6 * k2_6)
    nu = u + h * (B1 * du1 + B3 * du3 + B4 * du4 + B5 * du5 + B6 * du6)
    nw = w + h * (B1 * dw1 + B3 * dw3 + B4 * dw4 + B5 * dw5 + B6 * dw6)
    g1_7, g2_7, k1_7, k2_7 = tangent_accelerations(
        n1, n2, m1, m2, c1, c2, y1, y2, ca, cb, cc, cp, cq
    )

    err2 = (
        scaled_error2(h * (E1 * q1 + E3 * v1_3 + E4 * v1_4 + E5 * v1_5 + E6 * v1_6 + E7 * m1),
                 p1, n1, rtol, atol)
        + scaled_error2(h * (E1 * q2 + E3 * v2_3 + E4 * v2_4 + E5 * v2_5 + E6 * v2_6 + E7 * m2),
                   p2, n2, rtol, atol)
        + scaled_error2(h * (E1 * f1 + E3 * g1_3 + E4 * g1_4 + E5 * g1_5 + E6 * g1_6
                        + E7 * g1_7), q1, m1, rtol, atol)
        + scaled_error2(h * (E1 * f2 + E3 * g2_3 + E4 * g2_4 + E5 * g2_5 + E6 * g2_6
                        + E7 * g2_7), q2, m2, rtol, atol)
        + scaled_error2(h * (E1 * e1 + E3 * z1_3 + E4 * z1_4 + E5 * z1_5 + E6 * z1_6 + E7 * y1),
                   d1, c1, rtol, atol)
        + scaled_error2(h * (E1 * e2 + E3 * z2_3 + E4 * z2_4 + E5 * z2_5 + E6 * z2_6 + E7 * y2),
                   d2, c2, rtol, atol)
        + scaled_error2(h * (E1 * k1 + E3 * k1_3 + E4 * k1_4 + E5 * k1_5 + E6 * k1_6
                        + E7 * k1_7), e1, y1, rtol, atol)
        + scaled_error2(h * (E1 * k2 + E3 * k2_3 + E4 * k2_4 + E5 * k2_5 + E6 * k2_6
                        + E7 * k2_7), e2, y2, rtol, atol)
    ) * 0.125  # fmt: skip
    return n1, n2, m1, m2, g1_7, g2_7, c1, c2, y1, y2, k1_7, k2_7, nu, nw, err2


@njit(**INLINE)
def hermite(s, p0, p1, q0, q1, a0, a1, h):
    """A coordinate at fraction s in [0, 1] of a step of h s: quintic Hermite from its value,
    rate and acceleration at both ends (error O(h^6), below the step's own)."""
    d = p1 - p0
    u0 = h * q0
    u1 = h * q1
    v0 = h * h * a0
    v1 = h * h * a1
    c3 = 10.0 * d - 6.0 * u0 - 4.0 * u1 - 1.5 * v0 + 0.5 * v1
    c4 = -15.0 * d + 8.0 * u0 + 7.0 * u1 + 1.5 * v0 - v1
    c5 = 6.0 * d - 3.0 * u0 - 3.0 * u1 - 0.5 * v0 + 0.5 * v1
    return p0 + s * (u0 + s * (0.5 * v0 + s * (c3 + s * (c4 + s * c5))))


@njit(**INLINE)
def top_level(theta, two_pi_rule):
    """Which passage band an angle lies in: changes by one at each pass over the flip angle.

    Flip angle pi: the band changes at every odd multiple of pi (over the top);
    2 pi: at every non-zero multiple of 2 pi (a full turn). Branch-free floor and trunc.
    """
    x = theta / (2.0 * math.pi) if two_pi_rule else (theta + math.pi) / (2.0 * math.pi)
    r = (x + 6755399441055744.0) - 6755399441055744.0  # round to nearest
    fl = r - 1.0 if r > x else r  # floor
    ax = -x if x < 0.0 else x
    ra = (ax + 6755399441055744.0) - 6755399441055744.0
    tr = ra - 1.0 if ra > ax else ra  # floor(|x|)
    return (-tr if x < 0.0 else tr) if two_pi_rule else fl
