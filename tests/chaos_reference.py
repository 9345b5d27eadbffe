"""A slow, obvious reference for the chaos indicators: scipy's DOP853 on the variational system.

Independent of kernels/variational.py: the tangent's acceleration comes from complex-step
differentiation of the textbook accelerations (exact to rounding, no hand-derived Jacobian), the
whole system (state, tangent, MEGNO's two quadratures) goes to `solve_ivp`, and the tangent is
renormalised at its own interval (1 s, not the kernel's), restarting the solver each time.
"""

from __future__ import annotations

import cmath
import math

import numpy as np
from scipy.integrate import solve_ivp

_STEP = 1e-30  # complex step: f'(x) v = Im f(x + i h v) / h, exact to rounding for tiny h


def _accelerations(th1, th2, w1, w2, coeffs):
    ca, cb, cc, cp, cq = coeffs
    d = th1 - th2
    sd, cd = cmath.sin(d), cmath.cos(d)
    r1 = -cb * sd * w2 * w2 - cp * cmath.sin(th1)
    r2 = cb * sd * w1 * w1 - cq * cmath.sin(th2)
    det = ca * cc - (cb * cd) ** 2
    return (cc * r1 - cb * cd * r2) / det, (ca * r2 - cb * cd * r1) / det


def tangent_by_complex_step(state, delta, coeffs):
    """(accelerations, their derivative along delta) at a state, by the complex step."""
    z = [complex(x, _STEP * v) for x, v in zip(state, delta, strict=True)]
    a1, a2 = _accelerations(*z, coeffs)
    return (a1.real, a2.real), (a1.imag / _STEP, a2.imag / _STEP)


def _rhs(coeffs, tau2):
    def rhs(t, y):
        th1, th2, w1, w2, d1, d2, e1, e2, u, _w = y
        (a1, a2), (k1, k2) = tangent_by_complex_step((th1, th2, w1, w2), (d1, d2, e1, e2), coeffs)
        g = (d1 * e1 + d2 * e2 + tau2 * (e1 * k1 + e2 * k2)) / (
            d1 * d1 + d2 * d2 + tau2 * (e1 * e1 + e2 * e2)
        )
        return [w1, w2, a1, a2, e1, e2, k1, k2, t * g, 2 * u / t if t > 0 else 0.0]

    return rhs


def reference_indicators(
    th1: float,
    th2: float,
    coeffs: tuple[float, ...],
    tau: float,
    t_max: float,
    rtol: float = 1e-12,
    atol: float = 1e-12,
    interval: float = 1.0,
) -> tuple[float, float, np.ndarray]:
    """(lyapunov 1/s, MEGNO <Y>(t_max), final state) from rest, the tangent as the kernel's."""
    d = 1 / math.sqrt(2)
    y = np.array([th1, th2, 0.0, 0.0, d, d, 0.0, 0.0, 0.0, 0.0])
    rhs = _rhs(coeffs, tau * tau)
    t = 0.0
    log_sum = 0.0
    while t < t_max:
        end = min(t + interval, t_max)
        sol = solve_ivp(rhs, (t, end), y, method="DOP853", rtol=rtol, atol=atol)
        y = sol.y[:, -1].copy()
        norm = math.sqrt(y[4] ** 2 + y[5] ** 2 + tau * tau * (y[6] ** 2 + y[7] ** 2))
        log_sum += math.log(norm)
        y[4:8] /= norm
        t = end
    return log_sum / t_max, y[9] / t_max, y[:4]


def reference_set(
    starts: np.ndarray, coeffs: tuple[float, ...], tau: float, t_max: float
) -> dict[str, np.ndarray]:
    """Indicators at rtol = atol = 1e-12 and a check run at 1e-13 / 1e-14, per start.

    `converged`: the two agree on lambda and <Y> within 1e-3 (relative, or absolute below 1)
    and on the final state within 1e-6 (PHYSICS.md's well-conditioned starts). Elsewhere the
    trajectory is chaos-limited: its finite-time exponent depends on rounding by some 10 %,
    and only the sea's distribution of exponents can be compared.
    """
    fine = [reference_indicators(a, b, coeffs, tau, t_max) for a, b in starts]
    check = [reference_indicators(a, b, coeffs, tau, t_max, 1e-13, 1e-14) for a, b in starts]
    lyap = np.array([f[0] for f in fine])
    megno = np.array([f[1] for f in fine])
    close = [
        abs(f[0] - c[0]) <= 1e-3 * max(1.0, abs(f[0]))
        and abs(f[1] - c[1]) <= 1e-3 * max(1.0, abs(f[1]))
        and float(np.max(np.abs(f[2] - c[2]))) <= 1e-6
        for f, c in zip(fine, check, strict=True)
    ]
    return {"lyapunov": lyap, "megno": megno, "converged": np.array(close)}
