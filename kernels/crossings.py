"""Where within a step an angle first reaches the flip angle, on the step's interpolant.

The interpolant (dense_output.vern7_dense) is scanned at _SAMPLES points, so a pendulum that
pokes over the top and back inside one step is caught too; a bracketed crossing is refined by
regula falsi, a turn near the top by golden-section search for its highest point.
"""

import numpy as np
from numba import njit

from .dense_output import dense_value
from .jit import FLAGS

_SAMPLES = 16  # interpolant samples per step when looking for a crossing
_GOLDEN = 0.6180339887498949


@njit(**FLAGS)
def _excess(c, s, angle):
    return abs(dense_value(c, s)) - angle


@njit(**FLAGS)
def _root(c, lo, e_lo, hi, e_hi, angle):
    # The crossing in [lo, hi], where excess(lo) < 0 <= excess(hi), by regula falsi with the
    # Illinois rule (the end that stays twice in a row has its excess halved): superlinear, so
    # about 10 evaluations reach the last bits where bisection takes 60. The bracket holds at
    # every iteration, and the answer is its upper end: at or just after the crossing.
    side = 0
    for _ in range(100):
        if hi - lo <= 4e-16:
            break
        x = (lo * e_hi - hi * e_lo) / (e_hi - e_lo)
        if not (lo < x < hi):
            x = 0.5 * (lo + hi)
        e = _excess(c, x, angle)
        if e >= 0.0:
            hi, e_hi = x, e
            if side == 1:
                e_lo *= 0.5
            side = 1
        else:
            lo, e_lo = x, e
            if side == -1:
                e_hi *= 0.5
            side = -1
    return hi


@njit(**FLAGS)
def crossing(c, end, angle):
    """First s in (0, 1] where |theta(s)| reaches `angle` within a step, or -1.0 if none.

    c: the angle's interpolant over the step (dense_output.vern7_dense), end: its value at the
    step's end as the step computed it (what the event test saw). Scans the interpolant, so a
    pendulum that pokes over the top and back inside one step is caught too (PHYSICS.md's first
    trap); tests/test_flips.py::test_grazing_flip_inside_a_step.
    """
    prev = 0.0
    e_prev = abs(c[0]) - angle
    best_s = 0.0
    best_e = -np.inf
    for k in range(1, _SAMPLES + 1):
        s = k / _SAMPLES
        e = abs(end) - angle if k == _SAMPLES else _excess(c, s, angle)
        if e >= 0.0:
            return _root(c, prev, e_prev, s, e, angle)
        if e > best_e:
            best_e = e
            best_s = s
        prev = s
        e_prev = e
    if best_s >= 1.0:
        return -1.0
    # No sample is over: refine the highest interior sample by golden-section search.
    lo = best_s - 1.0 / _SAMPLES
    hi = best_s + 1.0 / _SAMPLES
    for _ in range(50):
        a = hi - _GOLDEN * (hi - lo)
        b = lo + _GOLDEN * (hi - lo)
        if _excess(c, a, angle) > _excess(c, b, angle):
            hi = b
        else:
            lo = a
    top = 0.5 * (lo + hi)
    e_top = _excess(c, top, angle)
    if e_top >= 0.0:
        start = best_s - 1.0 / _SAMPLES
        return _root(c, start, _excess(c, start, angle), top, e_top, angle)
    return -1.0
