"""The variational equations of the double pendulum and one Verner 7(6) step of them, on scalars.

A tangent vector delta = (d1, d2, e1, e2) (angle and rate perturbations, rad and rad/s) moves
with the exact Jacobian of the equations of motion: d' = e, e' = J_theta d + J_omega e. The
Jacobian is never formed: `circle_tangent` differentiates the acceleration formula along delta
(derived in the comments below; tests/test_chaos.py checks it against central finite
differences and complex-step derivatives), on the pieces of the same body
(`dynamics.circle_terms`), so the two cannot drift apart.

Tangent norms and dot products weigh the rates by tau^2 (tau = `Pendulum.time_scale`), so the
four components share one unit (rad): |delta|^2 = d1^2 + d2^2 + tau^2 (e1^2 + e2^2).

Beside the state and the tangent, the step carries MEGNO's two quadratures (Cincotta & Simo
2000): u' = t g and w' = 2 u / t, with g = (delta' . delta) / |delta|^2, so that
Y(t) = 2 u / t and <Y>(t) = w / t. g does not change when delta is rescaled, so the Benettin
renormalisation of delta leaves both untouched.

Kernel 2.4.0: the step is Verner's 7(6) pair of the flip lanes (`verner7`), on each arm's
(cos theta, sin theta, omega) as there (no trig in the step; (cos, sin) put back on the unit
circle after each step), the tangent, both quadratures and the two angles theta1, theta2 (whose
rate is omega: a quadrature too, which the flip count needs; nothing depends on it). One step's
system is a flat 14-tuple, `SYSTEM` in order. The error norm covers the state as the flip lanes
measure it (the tangential part of (c, s), the rate) and the four tangent components; the
quadratures and the angles follow at the accuracy of their integrands.
"""

import math

from numba import njit

from .dynamics import circle_terms
from .integrators import scaled_error2
from .jit import INLINE, PIECE
from .trig import sincos
from .verner7 import ERRORS, NODES, ROWS, WEIGHTS, project

# Each row length is one more compiled `_weighted`: stage 2's single term is taken apart, and the
# error's last one, so the error shares the weights' length (7), and no length 1 or 8 compiles.
_A21 = ROWS[0][0]
_ERRORS_HEAD = ERRORS[:7]  # over stages 1, 4 to 9
_E10 = ERRORS[7]  # stage 10
SYSTEM = ("c1", "s1", "w1", "c2", "s2", "w2", "th1", "th2", "d1", "d2", "e1", "e2", "u", "w")


@njit(**PIECE)
def circle_tangent(c1, s1, w1, c2, s2, w2, d1, d2, e1, e2, coeffs):
    """(th1'', th2'') in rad/s^2 and their derivatives along the tangent (d1, d2, e1, e2), from
    each arm's (cos, sin, omega): products only."""
    big_a, big_b, big_c, big_p, big_q = coeffs
    _, _, _, _, sd, cd, bc, rhs1, rhs2, inv_det, acc1, acc2 = circle_terms(
        s1, c1, s2, c2, w1, w2, big_a, big_b, big_c, big_p, big_q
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
def tangent_accelerations(th1, th2, w1, w2, d1, d2, e1, e2, big_a, big_b, big_c, big_p, big_q):
    """`circle_tangent` at angles th1, th2 (rad): one vectorizable sin/cos pair per angle."""
    s1, c1 = sincos(th1)
    s2, c2 = sincos(th2)
    coeffs = (big_a, big_b, big_c, big_p, big_q)
    return circle_tangent(c1, s1, w1, c2, s2, w2, d1, d2, e1, e2, coeffs)


@njit(**PIECE)
def growth_rate(d1, d2, e1, e2, f1, f2, tau2):
    """g = (delta' . delta) / |delta|^2 in 1/s, with delta' = (e1, e2, f1, f2)."""
    dot = d1 * e1 + d2 * e2 + tau2 * (e1 * f1 + e2 * f2)
    norm2 = d1 * d1 + d2 * d2 + tau2 * (e1 * e1 + e2 * e2)
    return dot / norm2


@njit(**PIECE)
def _rates(t, y, g1, g2, k1, k2, tau2):
    # The derivative of the system y (SYSTEM order) at time t with accelerations (g1, g2) and
    # tangent accelerations (k1, k2).
    du = t * growth_rate(y[8], y[9], y[10], y[11], k1, k2, tau2)
    dw = 2.0 * y[12] / t if t > 0.0 else 0.0
    w1 = y[2]
    w2 = y[5]
    return (-y[1] * w1, y[0] * w1, g1, -y[4] * w2, y[3] * w2, g2, w1, w2, y[10], y[11], k1, k2,
            du, dw)  # fmt: skip


@njit(**PIECE)
def _axpy(y, a, v):
    # y + a v, every component of the system (one compiled body for every use).
    return (
        y[0] + a * v[0], y[1] + a * v[1], y[2] + a * v[2], y[3] + a * v[3], y[4] + a * v[4],
        y[5] + a * v[5], y[6] + a * v[6], y[7] + a * v[7], y[8] + a * v[8], y[9] + a * v[9],
        y[10] + a * v[10], y[11] + a * v[11], y[12] + a * v[12], y[13] + a * v[13],
    )  # fmt: skip


@njit(**PIECE)
def _weighted(row, k):
    # sum_j row[j] k[j] over the stages that `row` weighs.
    acc = (
        row[0] * k[0][0], row[0] * k[0][1], row[0] * k[0][2], row[0] * k[0][3],
        row[0] * k[0][4], row[0] * k[0][5], row[0] * k[0][6], row[0] * k[0][7],
        row[0] * k[0][8], row[0] * k[0][9], row[0] * k[0][10], row[0] * k[0][11],
        row[0] * k[0][12], row[0] * k[0][13],
    )  # fmt: skip
    for j in range(1, len(row)):
        acc = _axpy(acc, row[j], k[j])
    return acc


@njit(**PIECE)
def _stage(t, y, h, v, tau2, coeffs):
    # The derivative at time t of the stage y + h v.
    x = _axpy(y, h, v)
    g1, g2, k1, k2 = circle_tangent(x[0], x[1], x[2], x[3], x[4], x[5], x[8], x[9], x[10],
                                    x[11], coeffs)  # fmt: skip
    return _rates(t, x, g1, g2, k1, k2, tau2)


@njit(**PIECE)
def variational_step(t, y, f1, f2, k1, k2, h, rtol, atol, tau2, coeffs):
    """One Verner 7(6) step of the system y (`SYSTEM` order) from time t (s), branch-free.

    (f1, f2) and (k1, k2): the accelerations of the state and the tangent at the start.
    Returns the new system (on the unit circle), its four accelerations at the end and the
    squared RMS scaled error of the eight state and tangent components.
    """
    r1 = _rates(t, y, f1, f2, k1, k2, tau2)
    r2 = _stage(t + NODES[0] * h, y, h * _A21, r1, tau2, coeffs)
    r3 = _stage(t + NODES[1] * h, y, h, _weighted(ROWS[1], (r1, r2)), tau2, coeffs)
    r4 = _stage(t + NODES[2] * h, y, h, _weighted(ROWS[2], (r1, r3)), tau2, coeffs)
    r5 = _stage(t + NODES[3] * h, y, h, _weighted(ROWS[3], (r1, r3, r4)), tau2, coeffs)
    r6 = _stage(t + NODES[4] * h, y, h, _weighted(ROWS[4], (r1, r3, r4, r5)), tau2, coeffs)
    r7 = _stage(t + NODES[5] * h, y, h, _weighted(ROWS[5], (r1, r3, r4, r5, r6)), tau2, coeffs)
    r8 = _stage(t + NODES[6] * h, y, h, _weighted(ROWS[6], (r1, r3, r4, r5, r6, r7)), tau2, coeffs)
    r9 = _stage(
        t + NODES[7] * h, y, h, _weighted(ROWS[7], (r1, r3, r4, r5, r6, r7, r8)), tau2, coeffs
    )
    r10 = _stage(t + NODES[8] * h, y, h, _weighted(ROWS[8], (r1, r3, r4, r5, r6, r7)), tau2, coeffs)
    n = _axpy(y, h, _weighted(WEIGHTS, (r1, r4, r5, r6, r7, r8, r9)))
    e = _axpy(_weighted(_ERRORS_HEAD, (r1, r4, r5, r6, r7, r8, r9)), _E10, r10)  # error / h
    err2 = 0.0
    for i in (0, 3):  # per arm: the tangential part of the (c, s) error, and the rate's
        tangential = h * (n[i] * e[i + 1] - n[i + 1] * e[i])
        err2 += scaled_error2(tangential, 1.0, 1.0, rtol, atol)
        err2 += scaled_error2(h * e[i + 2], y[i + 2], n[i + 2], rtol, atol)
    for i in range(8, 12):  # the tangent
        err2 += scaled_error2(h * e[i], y[i], n[i], rtol, atol)
    arm1 = project((n[0], n[1], n[2]))
    arm2 = project((n[3], n[4], n[5]))
    n = (arm1[0], arm1[1], n[2], arm2[0], arm2[1], n[5], n[6], n[7], n[8], n[9], n[10], n[11],
         n[12], n[13])  # fmt: skip
    g1, g2, q1, q2 = circle_tangent(n[0], n[1], n[2], n[3], n[4], n[5], n[8], n[9], n[10], n[11],
                                    coeffs)  # fmt: skip
    return n, g1, g2, q1, q2, 0.125 * err2


@njit(**PIECE)
def hermite(s, p0, p1, q0, q1, a0, a1, h):
    """A coordinate at fraction s in [0, 1] of a step of h s: quintic Hermite from its value,
    rate and acceleration at both ends (error O(h^6)). It only decides whether an angle that
    turns round within a step near the top passes it (chaos_core._passes_with_turn): flip counts
    agree with a densely sampled trajectory (tests/test_chaos.py)."""
    d = p1 - p0
    u0 = h * q0
    u1 = h * q1
    v0 = h * h * a0
    v1 = h * h * a1
    c3 = 10.0 * d - 6.0 * u0 - 4.0 * u1 - 1.5 * v0 + 0.5 * v1
    c4 = -15.0 * d + 8.0 * u0 + 7.0 * u1 + 1.5 * v0 - v1
    c5 = 6.0 * d - 3.0 * u0 - 3.0 * u1 - 0.5 * v0 + 0.5 * v1
    return p0 + s * (u0 + s * (0.5 * v0 + s * (c3 + s * (c4 + s * c5))))


@njit(**PIECE)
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
