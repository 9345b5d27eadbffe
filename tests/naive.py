"""Slow, obvious references for the kernels.

- `scipy_flip`: scipy's DOP853 with event location (the accuracy oracle of PHYSICS.md).
- `loop_flip_times`: a plain per-point numba loop (math.sin, no lanes, no island or mirror
  shortcuts) with the same DP5(4) method and tolerance as the kernel: the speed baseline.
- `rk4_flip_times`: per-point fixed-step RK4 with a linear crossing (PHYSICS.md's cost figure).
"""

import math

import numpy as np
from numba import njit
from scipy.integrate import solve_ivp

import kernels.integrators as dp


def _rhs(coeffs):
    ca, cb, cc, cp, cq = coeffs

    def rhs(_t, y):
        th1, th2, w1, w2 = y
        d = th1 - th2
        sd, cd = math.sin(d), math.cos(d)
        r1 = -cb * sd * w2 * w2 - cp * math.sin(th1)
        r2 = cb * sd * w1 * w1 - cq * math.sin(th2)
        det = ca * cc - (cb * cd) ** 2
        return [w1, w2, (cc * r1 - cb * cd * r2) / det, (ca * r2 - cb * cd * r1) / det]

    return rhs


def scipy_flip(th1, th2, coeffs, t_max, watch, angle, rtol=1e-12, atol=1e-12, max_step=0.01):
    """(flip time or inf, state at the flip or at t_max) by DOP853 with events.

    `watch` lists the state indices (0: first, 1: second) whose |angle| reaching `angle` is a
    flip. max_step bounds the step so that a poke over the top inside one step is not missed.
    """
    events = []
    for k in watch:
        for sign in (1.0, -1.0):

            def event(_t, y, k=k, sign=sign):
                return y[k] - sign * angle

            event.terminal = True
            events.append(event)
    sol = solve_ivp(
        _rhs(coeffs), (0.0, t_max), [th1, th2, 0.0, 0.0], method="DOP853",
        rtol=rtol, atol=atol, events=events, max_step=max_step,
    )  # fmt: skip
    hits = [(te[0], ye[0]) for te, ye in zip(sol.t_events, sol.y_events, strict=True) if len(te)]
    if hits:
        return min(hits, key=lambda hit: hit[0])
    return math.inf, sol.y[:, -1]


@njit(cache=True)
def _acc(th1, th2, w1, w2, ca, cb, cc, cp, cq):
    d = th1 - th2
    sd, cd = math.sin(d), math.cos(d)
    r1 = -cb * sd * w2 * w2 - cp * math.sin(th1)
    r2 = cb * sd * w1 * w1 - cq * math.sin(th2)
    det = ca * cc - (cb * cd) ** 2
    return (cc * r1 - cb * cd * r2) / det, (ca * r2 - cb * cd * r1) / det


@njit(cache=True)
def _f(y, c, k):
    # Derivative of y into k (no allocation: the loops below allocate once per call).
    k[0] = y[2]
    k[1] = y[3]
    k[2], k[3] = _acc(y[0], y[1], y[2], y[3], c[0], c[1], c[2], c[3], c[4])


@njit(cache=True)
def _over(y, watch1, watch2, angle):
    return (watch1 and abs(y[0]) >= angle) or (watch2 and abs(y[1]) >= angle)


@njit(cache=True)
def _linear_fraction(y, yn, watch1, watch2, angle):
    s = 1.0
    for k, w in ((0, watch1), (1, watch2)):
        if w and abs(yn[k]) >= angle:
            a0, a1 = abs(y[k]) - angle, abs(yn[k]) - angle
            s = min(s, a0 / (a0 - a1))
    return s


# Dormand-Prince 5(4) as a table, for the per-point loop.
_A = np.array([
    [0, 0, 0, 0, 0, 0],
    [dp.A21, 0, 0, 0, 0, 0],
    [dp.A31, dp.A32, 0, 0, 0, 0],
    [dp.A41, dp.A42, dp.A43, 0, 0, 0],
    [dp.A51, dp.A52, dp.A53, dp.A54, 0, 0],
    [dp.A61, dp.A62, dp.A63, dp.A64, dp.A65, 0],
    [dp.B1, 0, dp.B3, dp.B4, dp.B5, dp.B6],
])  # fmt: skip
_E = np.array([dp.E1, 0, dp.E3, dp.E4, dp.E5, dp.E6, dp.E7])


@njit(cache=True)
def loop_flip_times(theta1, theta2, coeffs, t_max, watch1, watch2, angle, rtol, atol):
    """Per point: DP5(4), the kernel's tolerance and a linear crossing (no SIMD, no shortcuts)."""
    c = np.array(coeffs)
    out = np.full(theta1.shape[0], np.inf)
    tau = math.sqrt(c[2] / c[4])
    k = np.empty((7, 4))
    y = np.empty(4)
    yn = np.empty(4)
    for i in range(theta1.shape[0]):
        y[:] = (theta1[i], theta2[i], 0.0, 0.0)
        _f(y, c, k[0])
        t, h = 0.0, 1e-2 * tau
        while t < t_max:
            h = min(h, t_max - t)
            for s in range(1, 7):
                for m in range(4):
                    acc = 0.0
                    for r in range(s):
                        acc += _A[s, r] * k[r, m]
                    yn[m] = y[m] + h * acc
                _f(yn, c, k[s])
            err = 0.0
            for m in range(4):
                e = 0.0
                for r in range(7):
                    e += _E[r] * k[r, m]
                sc = atol + rtol * max(abs(y[m]), abs(yn[m]))
                err += (h * e / sc) ** 2
            err = math.sqrt(err / 4)
            fac = min(5.0, max(0.2, 0.9 * err**-0.2)) if err > 0 else 5.0
            if err <= 1.0:
                if _over(yn, watch1, watch2, angle):
                    out[i] = t + h * _linear_fraction(y, yn, watch1, watch2, angle)
                    break
                t += h
                y[:] = yn
                k[0] = k[6]
                h = min(h * fac, 0.25 * tau)
            else:
                h = h * min(fac, 1.0)
    return out


@njit(cache=True)
def rk4_flip_times(theta1, theta2, coeffs, t_max, watch1, watch2, angle, dt):
    """Per point: fixed-step RK4 with a linear crossing (PHYSICS.md's 5,000 points/s loop)."""
    c = np.array(coeffs)
    out = np.full(theta1.shape[0], np.inf)
    steps = int(math.ceil(t_max / dt))
    k = np.empty((4, 4))
    y = np.empty(4)
    ys = np.empty(4)
    for i in range(theta1.shape[0]):
        y[:] = (theta1[i], theta2[i], 0.0, 0.0)
        for n in range(steps):
            _f(y, c, k[0])
            for m in range(4):
                ys[m] = y[m] + 0.5 * dt * k[0, m]
            _f(ys, c, k[1])
            for m in range(4):
                ys[m] = y[m] + 0.5 * dt * k[1, m]
            _f(ys, c, k[2])
            for m in range(4):
                ys[m] = y[m] + dt * k[2, m]
            _f(ys, c, k[3])
            for m in range(4):
                ys[m] = y[m] + dt / 6.0 * (k[0, m] + 2 * k[1, m] + 2 * k[2, m] + k[3, m])
            if _over(ys, watch1, watch2, angle):
                out[i] = (n + _linear_fraction(y, ys, watch1, watch2, angle)) * dt
                break
            y[:] = ys
    return out
