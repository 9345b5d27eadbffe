"""Where within a step an arm first flips, on the step's interpolant of its (cos, sin).

The lanes carry cos and sin of each angle and its signed passages over the top (`turns`,
kernels/state.py), so |theta| reaching pi is sin theta changing sign where cos theta < 0, and
|theta| reaching 2 pi is sin theta changing sign where cos theta > 0 after one net passage over
the top (`flip_side`). `sine_crossing` finds the first sign change of the sine's interpolant
with `crossing`, the search for where |p(s)| first reaches a level: the interpolant is scanned at
_SAMPLES points, so a pendulum that pokes over the top and back inside one step is caught too; a
bracketed crossing is refined by regula falsi, a turn near the level by golden-section search for
its highest point.
"""

import numpy as np
from numba import njit

from .dense_output import dense_value
from .jit import FLAGS, INLINE

_SAMPLES = 16  # interpolant samples per step when looking for a crossing
_GOLDEN = 0.6180339887498949
# The level for `crossing` on 2 - sigma sin(s), whose |.| - 2 is -sigma sin(s) (|sin| <= 1 < 2).
_LEVEL = 2.0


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


@njit(**INLINE)
def flip_side(c, turns, full_turn):
    """Whether a sign change of sin theta where cos theta = c is the flip: over the top
    (c < 0) for the pi rule; for the 2 pi rule, the bottom after one net passage over the top."""
    return (c > 0.0) & (turns != 0.0) if full_turn else c < 0.0


@njit(**INLINE)
def near_flip(c0, c1, s0, s1, w0, w1, turns, h, full_turn):
    """Whether an arm may flip in a step from (c0, s0, w0) to (c1, s1, w1) of h seconds."""
    # True when the arm may flip during the step: sin changes sign (or touches 0) with cos on
    # the flip's side, or omega changes sign close enough to that point that the turn could
    # pass it (a poke over the top and back inside the step).
    there = flip_side(c0, turns, full_turn) | flip_side(c1, turns, full_turn)
    a0 = abs(s0)
    a1 = abs(s1)
    gap = a0 if a0 < a1 else a1
    turning = (w0 * w1 <= 0.0) & (gap <= h * (abs(w0) + abs(w1)))
    return there & ((s0 * s1 <= 0.0) | turning)


@njit(**INLINE)
def past_flip(c1, s0, s1, turns, full_turn):
    """Whether the step certainly ends past the flip."""
    # The step certainly ends past the flip: sin changed sign and cos has the flip's sign.
    return (s0 * s1 < 0.0) & flip_side(c1, turns, full_turn)


@njit(**INLINE)
def top_passes(c0, c1, s0, s1):
    """The arm's net passages over the top in a step (the count of kernels/state.py)."""
    # Net passages over the top in the step: +1 upward (sin from + to -), -1 downward. A sign
    # change of sin nearer the top than the bottom: a step turns the angle by far less than pi.
    top = (s0 * s1 < 0.0) & (c0 + c1 < 0.0)
    return (1.0 if s0 > 0.0 else -1.0) if top else 0.0


@njit(**FLAGS)
def sine_crossing(cpoly, spoly, s_end, turns, full_turn):
    """First step fraction in (0, 1] where the arm flips, or -1.0 if none.

    cpoly, spoly: the interpolants of cos and sin over the step (dense_output.vern7_dense);
    s_end: sin at the step's end as the step computed it (what the event test saw); turns: the
    passages over the top at the step's start. The first sign change of sin from its sign at the
    start, if cos there is on the flip's side: with p = 2 - sigma sin (sigma that sign), where
    |p| first reaches 2 (tests/test_flips.py::test_grazing_flip_inside_a_step).
    """
    sigma = 1.0 if spoly[0] > 0.0 else -1.0
    p = (
        _LEVEL - sigma * spoly[0], -sigma * spoly[1], -sigma * spoly[2], -sigma * spoly[3],
        -sigma * spoly[4], -sigma * spoly[5], -sigma * spoly[6], -sigma * spoly[7],
    )  # fmt: skip
    frac = crossing(p, _LEVEL - sigma * s_end, _LEVEL)
    if frac < 0.0 or not flip_side(dense_value(cpoly, frac), turns, full_turn):
        return -1.0
    return frac
