"""Whole trajectories at requested times (for animations and energy checks)."""

import numpy as np
import numpy.typing as npt
from numba import njit

from .dynamics import accelerations, coefficients
from .flips import TRAJECTORY_TOLERANCE, as_angles, time_scale
from .integrators import dp5_step, step_factor
from .trig import FASTMATH


@njit(nogil=True, fastmath=FASTMATH, error_model="numpy", cache=True)
def simulate_core(theta1, theta2, times, out, coeffs, rtol, atol, h0, h_max):
    """out[i, k] = (th1, th2, w1, w2) of point i at times[k] (s, non-decreasing, >= 0)."""
    ca, cb, cc, cp, cq = coeffs
    for i in range(theta1.shape[0]):
        p1, p2, q1, q2 = theta1[i], theta2[i], 0.0, 0.0
        f1, f2 = accelerations(p1, p2, q1, q2, ca, cb, cc, cp, cq)
        t = 0.0
        h = h0
        for k in range(times.shape[0]):
            target = times[k]
            while t < target:
                # Land exactly on the requested time rather than interpolating to it.
                last = h >= target - t
                hs = target - t if last else h
                n1, n2, m1, m2, g1, g2, err2 = dp5_step(
                    p1, p2, q1, q2, f1, f2, hs, rtol, atol, ca, cb, cc, cp, cq
                )
                fac = step_factor(err2)
                if err2 <= 1.0:
                    p1, p2, q1, q2, f1, f2 = n1, n2, m1, m2, g1, g2
                    t = target if last else t + hs
                    if not last:
                        h = hs * fac
                else:
                    h = hs * min(fac, 1.0)
                h = min(h, h_max)
            out[i, k, 0] = p1
            out[i, k, 1] = p2
            out[i, k, 2] = q1
            out[i, k, 3] = q2


def simulate(
    theta1: npt.ArrayLike,
    theta2: npt.ArrayLike,
    times: npt.ArrayLike,
    model: str = "point",
    g: float = 9.81,
    length: float = 1.0,
    mass: float = 1.0,
    length2: float | None = None,
    mass2: float | None = None,
    rtol: float = TRAJECTORY_TOLERANCE,
    atol: float = TRAJECTORY_TOLERANCE,
) -> npt.NDArray[np.float64]:
    """States from rest, shape (points, times, 4): th1, th2 (rad), w1, w2 (rad/s), never wrapped."""
    a, b = as_angles(np.atleast_1d(theta1), np.atleast_1d(theta2))
    ts = np.ascontiguousarray(np.atleast_1d(times), dtype=np.float64)
    if ts.ndim != 1 or not np.all(np.isfinite(ts)) or np.any(ts < 0):
        raise ValueError("times: expected a 1-D array of finite times >= 0 (s)")
    if np.any(np.diff(ts) < 0):
        raise ValueError("times: must be non-decreasing")
    coeffs = coefficients(model, g, length, mass, length2, mass2)
    out = np.empty((a.shape[0], ts.shape[0], 4))
    tau = time_scale(coeffs)
    simulate_core(a, b, ts, out, coeffs, float(rtol), float(atol), 1e-2 * tau, 0.25 * tau)
    return out
