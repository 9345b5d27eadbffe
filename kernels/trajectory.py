"""Whole trajectories at requested times (for animations and energy checks)."""

import numpy as np
import numpy.typing as npt
from numba import njit

from .dynamics import SEED_PENDULUM, Pendulum, accelerations
from .integrators import dp5_step, step_factor
from .jit import FLAGS
from .starts import as_angles

# For whole trajectories: energy drifts well under 1e-6 m g l over 25 s at this
# (tests/test_trajectory.py).
TRAJECTORY_TOLERANCE = 5e-10


@njit(nogil=True, **FLAGS)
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
    physics: Pendulum = SEED_PENDULUM,
    *,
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
    out = np.empty((a.shape[0], ts.shape[0], 4))
    tau = physics.time_scale()
    simulate_core(
        a, b, ts, out, physics.coefficients(), float(rtol), float(atol), 1e-2 * tau, 0.25 * tau
    )
    return out
