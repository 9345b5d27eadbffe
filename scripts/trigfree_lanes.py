"""A prototype of the flip-time lanes with no trig in the right-hand side (issue 21, item 3).

Each arm is integrated as (c, s, w) = (cos theta, sin theta, omega), with c' = -s w, s' = c w and
w' from the same 2x2 solve as kernels/dynamics.py, whose sin(th1 - th2) and cos(th1 - th2) are
products of the four values: no sincos anywhere in the step. The method is the kernel's Verner
7(6) pair (its doubles, imported from kernels/verner7.py), the flips are located on Verner's
interpolant of s and c (kernels/dense_output.py's weights), the lane loop is a copy of
kernels/flip_core.py's with six components per lane instead of four. What changes:

- the error norm: the tangential component -s e_c + c e_s of each arm's (c, s) error (the error
  of the angle, to first order), scaled by atol + rtol (a unit vector has magnitude 1), and the
  rates' error as today; the radial component (drift off the unit circle) is not in the norm;
- the drift: with `renorm`, each step's new (c, s) is put back on the unit circle (a two-term
  series for 1 / sqrt(c^2 + s^2), exact to 1e-19 at the drifts a step makes) before the
  accelerations at its end are evaluated; without it the drift accumulates;
- the flip test: |theta| reaching pi is s changing sign while c < 0; for the 2 pi rule each lane
  keeps a signed count k of passages over the top (+1 upward), and |theta| reaching 2 pi is s
  changing sign while c > 0 and k != 0.

Never imported by the kernels; scripts/bench_trig.py measures it against today's lanes. Mirror
symmetry holds bit for bit (every operation is odd or even in (s, w), tests/test_trigfree.py).
Not done in the prototype: saving and resuming lane states (`continue_flips`; the state would
gain the counters k), and the chaos lanes.
"""

import math

import numpy as np
from numba import njit

import kernels.dense_output as dn
import kernels.verner7 as v7
from kernels.crossings import crossing
from kernels.dense_output import dense_value
from kernels.integrators import scaled_error2
from kernels.jit import FLAGS
from kernels.starts import as_angles
from kernels.trig import sincos

LANES = 64

# Lane fields, offsets into one flat array (as in kernels/flip_core.py).
C1, S1, W1, C2, S2, W2, F1, F2, T, H = (k * LANES for k in range(10))
OC1, OS1, OW1, OC2, OS2, OW2, OF1, OF2, OT, OH = (k * LANES for k in range(10, 20))
K1, K2, OK1, OK2, EVENT, ENDED, OK = (k * LANES for k in range(20, 27))
_FIELDS = 27
_BATCH_FIELDS = (C1, S1, W1, C2, S2, W2, F1, F2, OC1, OS1, OW1, OC2, OS2, OW2, OF1, OF2, OT, OH,
                 OK1, OK2)  # fmt: skip

# Verner's 7(6) rows, each (coefficients, the stages they weigh), from kernels/verner7.py.
_ROW = {
    i: tuple(getattr(v7, f"_A{i}_{j}") for j in range(1, i) if hasattr(v7, f"_A{i}_{j}"))
    for i in range(2, 11)
}
_B = tuple(getattr(v7, f"_B{j}") for j in (1, 4, 5, 6, 7, 8, 9))
_E = tuple(getattr(v7, f"_E{j}") for j in (1, 4, 5, 6, 7, 8, 9, 10))
# The interpolant's extra stages (12 to 16) and weights, from kernels/dense_output.py.
_XCOLS = (1, 4, 5, 6, 7, 8, 9, 11, 12, 13)
_X = {
    i: tuple(getattr(dn, f"_X{i}_{j}") for j in _XCOLS if hasattr(dn, f"_X{i}_{j}"))
    for i in range(12, 17)
}
_WSTAGES = (1, 4, 5, 6, 7, 8, 9, 11, 12, 13, 14, 15, 16)
_W = tuple(getattr(dn, f"_W{i}") for i in _WSTAGES)
_R2, _R3, _R4, _R5, _R6 = _ROW[2], _ROW[3], _ROW[4], _ROW[5], _ROW[6]
_R7, _R8, _R9, _R10 = _ROW[7], _ROW[8], _ROW[9], _ROW[10]
_X12, _X13, _X14, _X15, _X16 = _X[12], _X[13], _X[14], _X[15], _X[16]
_LEVEL = 2.0  # crossing()'s angle for the transformed sine polynomial (see _sine_crossing)


@njit(inline="always", **FLAGS)
def accelerations_cs(c1, s1, w1, c2, s2, w2, ca, cb, cc, cp, cq):
    """(th1'', th2'') in rad/s^2 from cosines and sines: products only."""
    sd = s1 * c2 - c1 * s2  # sin(th1 - th2)
    cd = c1 * c2 + s1 * s2  # cos(th1 - th2)
    bc = cb * cd
    rhs1 = -cb * sd * w2 * w2 - cp * s1
    rhs2 = cb * sd * w1 * w1 - cq * s2
    inv_det = 1.0 / (ca * cc - bc * bc)
    return (cc * rhs1 - bc * rhs2) * inv_det, (ca * rhs2 - bc * rhs1) * inv_det


@njit(inline="always", **FLAGS)
def _comb(y, h, row, k):
    # y + h sum_j row[j] k[j] for one arm's (c, s, w), k a tuple of (c', s', w') triples.
    dc = row[0] * k[0][0]
    ds = row[0] * k[0][1]
    dw = row[0] * k[0][2]
    for j in range(1, len(row)):
        dc += row[j] * k[j][0]
        ds += row[j] * k[j][1]
        dw += row[j] * k[j][2]
    return (y[0] + h * dc, y[1] + h * ds, y[2] + h * dw)


@njit(inline="always", **FLAGS)
def _rates(y, g):
    # (c', s', w') of an arm at state y = (c, s, w) with acceleration g.
    return (-y[1] * y[2], y[0] * y[2], g)


@njit(inline="always", **FLAGS)
def _stage(ya, yb, h, row, ka, kb, coeffs):
    ca, cb, cc, cp, cq = coeffs
    xa = _comb(ya, h, row, ka)
    xb = _comb(yb, h, row, kb)
    ga, gb = accelerations_cs(xa[0], xa[1], xa[2], xb[0], xb[1], xb[2], ca, cb, cc, cp, cq)
    return _rates(xa, ga), _rates(xb, gb)


@njit(inline="always", **FLAGS)
def tf_stages(ya, yb, fa, fb, h, coeffs):
    """The derivatives of both arms at stages 1 and 3 to 10, as two 9-tuples of triples."""
    k1a, k1b = _rates(ya, fa), _rates(yb, fb)
    k2a, k2b = _stage(ya, yb, h, _R2, (k1a,), (k1b,), coeffs)
    k3a, k3b = _stage(ya, yb, h, _R3, (k1a, k2a), (k1b, k2b), coeffs)
    k4a, k4b = _stage(ya, yb, h, _R4, (k1a, k3a), (k1b, k3b), coeffs)
    k5a, k5b = _stage(ya, yb, h, _R5, (k1a, k3a, k4a), (k1b, k3b, k4b), coeffs)
    k6a, k6b = _stage(ya, yb, h, _R6, (k1a, k3a, k4a, k5a), (k1b, k3b, k4b, k5b), coeffs)
    k7a, k7b = _stage(ya, yb, h, _R7, (k1a, k3a, k4a, k5a, k6a), (k1b, k3b, k4b, k5b, k6b),
                      coeffs)  # fmt: skip
    k8a, k8b = _stage(ya, yb, h, _R8, (k1a, k3a, k4a, k5a, k6a, k7a),
                      (k1b, k3b, k4b, k5b, k6b, k7b), coeffs)  # fmt: skip
    k9a, k9b = _stage(ya, yb, h, _R9, (k1a, k3a, k4a, k5a, k6a, k7a, k8a),
                      (k1b, k3b, k4b, k5b, k6b, k7b, k8b), coeffs)  # fmt: skip
    k10a, k10b = _stage(ya, yb, h, _R10, (k1a, k3a, k4a, k5a, k6a, k7a),
                        (k1b, k3b, k4b, k5b, k6b, k7b), coeffs)  # fmt: skip
    return (
        (k1a, k3a, k4a, k5a, k6a, k7a, k8a, k9a, k10a),
        (k1b, k3b, k4b, k5b, k6b, k7b, k8b, k9b, k10b),
    )


@njit(inline="always", **FLAGS)
def _arm_error2(y, n, k, h, rtol, atol):
    # The arm's squared scaled error: the tangential part of (c, s) and the rate.
    e = _comb((0.0, 0.0, 0.0), h, _E, (k[0], k[2], k[3], k[4], k[5], k[6], k[7], k[8]))
    tangential = n[0] * e[1] - n[1] * e[0]
    return scaled_error2(tangential, 1.0, 1.0, rtol, atol) + scaled_error2(
        e[2], y[2], n[2], rtol, atol
    )


@njit(inline="always", **FLAGS)
def _project(n, renorm):
    # Back onto the unit circle: 1/sqrt(r2) = 1 - d/2 + 3 d^2/8 + O(d^3), d = r2 - 1 ~ tol.
    d = n[0] * n[0] + n[1] * n[1] - 1.0
    f = 1.0 + d * (-0.5 + 0.375 * d)
    f = f if renorm else 1.0
    return (n[0] * f, n[1] * f, n[2])


@njit(inline="always", **FLAGS)
def tf_step(ya, yb, fa, fb, h, rtol, atol, coeffs, renorm):
    """One Verner 7(6) step of both arms' (c, s, w) with accelerations (fa, fb) at the start.

    Returns the new states, their accelerations and the squared RMS scaled error.
    """
    ca, cb, cc, cp, cq = coeffs
    ka, kb = tf_stages(ya, yb, fa, fb, h, coeffs)
    na = _comb(ya, h, _B, (ka[0], ka[2], ka[3], ka[4], ka[5], ka[6], ka[7]))
    nb = _comb(yb, h, _B, (kb[0], kb[2], kb[3], kb[4], kb[5], kb[6], kb[7]))
    err2 = 0.25 * (_arm_error2(ya, na, ka, h, rtol, atol) + _arm_error2(yb, nb, kb, h, rtol, atol))
    na = _project(na, renorm)
    nb = _project(nb, renorm)
    ga, gb = accelerations_cs(na[0], na[1], na[2], nb[0], nb[1], nb[2], ca, cb, cc, cp, cq)
    return na, nb, ga, gb, err2


@njit(inline="always", **FLAGS)
def _axpy(c, r, w):
    return (
        c[0] + r * w[0], c[1] + r * w[1], c[2] + r * w[2], c[3] + r * w[3], c[4] + r * w[4],
        c[5] + r * w[5], c[6] + r * w[6],
    )  # fmt: skip


@njit(inline="always", **FLAGS)
def _poly(y0, h, k, part):
    # The coefficients of s^0 .. s^7 of component `part` (0: c, 1: s) over the step, from the
    # derivatives k at the interpolant's 13 stages (kernels/dense_output.py's weights).
    c = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    for i in range(len(k)):
        c = _axpy(c, k[i][part], _W[i])
    return (y0, h * c[0], h * c[1], h * c[2], h * c[3], h * c[4], h * c[5], h * c[6])


@njit(inline="always", **FLAGS)
def tf_dense(ya, yb, fa, fb, h, na, nb, ga, gb, coeffs):
    """Verner's interpolant of both arms' c and s over an accepted step (polynomials in the
    step fraction, 8 coefficients each): (c1, s1, c2, s2). Two more evaluations than the step.
    """
    ka, kb = tf_stages(ya, yb, fa, fb, h, coeffs)
    k11a, k11b = _rates(na, ga), _rates(nb, gb)
    ua = (ka[0], ka[2], ka[3], ka[4], ka[5], ka[6], ka[7], k11a)
    ub = (kb[0], kb[2], kb[3], kb[4], kb[5], kb[6], kb[7], k11b)
    k12a, k12b = _stage(ya, yb, h, _X12, ua, ub, coeffs)
    ua2 = ua + (k12a,)
    ub2 = ub + (k12b,)
    k13a, k13b = _stage(ya, yb, h, _X13, ua2, ub2, coeffs)
    ua3 = ua2 + (k13a,)
    ub3 = ub2 + (k13b,)
    # Stages 14 to 16 need no accelerations: the angles' derivatives are -s w and c w.
    k14a = _rates(_comb(ya, h, _X14, ua3), 0.0)
    k15a = _rates(_comb(ya, h, _X15, ua3), 0.0)
    k16a = _rates(_comb(ya, h, _X16, ua3), 0.0)
    k14b = _rates(_comb(yb, h, _X14, ub3), 0.0)
    k15b = _rates(_comb(yb, h, _X15, ub3), 0.0)
    k16b = _rates(_comb(yb, h, _X16, ub3), 0.0)
    wa = ua3 + (k14a, k15a, k16a)
    wb = ub3 + (k14b, k15b, k16b)
    return (
        _poly(ya[0], h, wa, 0), _poly(ya[1], h, wa, 1),
        _poly(yb[0], h, wb, 0), _poly(yb[1], h, wb, 1),
    )  # fmt: skip


@njit(inline="always", **FLAGS)
def _target(c, k, full_turn):
    # Whether a sign change of s at this c is the flip: the top (c < 0), or for the 2 pi rule
    # the bottom after one net passage over the top.
    return (c > 0.0) & (k != 0.0) if full_turn else c < 0.0


@njit(inline="always", **FLAGS)
def _near(c0, c1, s0, s1, w0, w1, k, h, full_turn):
    # The flip may happen in the step: s changes sign (or touches 0) where c has the flip's
    # sign, or omega changes sign close enough to that point that the turn could pass it.
    there = _target(c0, k, full_turn) | _target(c1, k, full_turn)
    a0 = abs(s0)
    a1 = abs(s1)
    gap = a0 if a0 < a1 else a1
    turns = (w0 * w1 <= 0.0) & (gap <= h * (abs(w0) + abs(w1)))
    return there & ((s0 * s1 <= 0.0) | turns)


@njit(inline="always", **FLAGS)
def _over(c1, s0, s1, k, full_turn):
    # The step certainly ends past the flip: s changed sign and c has the flip's sign.
    return (s0 * s1 < 0.0) & _target(c1, k, full_turn)


@njit(inline="always", **FLAGS)
def _passes(c0, c1, s0, s1):
    # Net passages over the top in the step: +1 upward (s from + to -), -1 downward.
    top = (s0 * s1 < 0.0) & (c0 + c1 < 0.0)  # a sign change nearer the top than the bottom
    return (1.0 if s0 > 0.0 else -1.0) if top else 0.0


@njit(nogil=True, **FLAGS)
def trigfree_core(
    theta1, theta2, out, coeffs, t_max, watch1, watch2, full_turn, rtol, atol, h0, h_max,
    renorm, steps,
):  # fmt: skip
    """out[i]: the first time |theta_k| reaches pi (2 pi with `full_turn`), watched k, or inf.

    As kernels.flip_core.flip_times_core (same lanes, refills, batches, step controller), on
    (cos, sin, omega) per arm; `steps`, if it has rows, counts accepted and rejected attempts.
    """
    n = theta1.shape[0]
    lane = np.zeros(_FIELDS * LANES)
    point = np.full(LANES, -1, dtype=np.int64)
    counting = steps.shape[0] > 0
    batch = np.zeros(_FIELDS * LANES)
    batched = np.zeros(LANES, dtype=np.int64)
    sure = np.zeros(LANES, dtype=np.bool_)
    queued = 0
    taken = 0
    active = 0
    for j in range(LANES):
        if taken < n:
            _load(lane, point, j, taken, theta1, theta2, h0, coeffs)
            taken += 1
            active += 1

    while active > 0:
        retiring = False
        for j in range(LANES):
            ya = (lane[C1 + j], lane[S1 + j], lane[W1 + j])
            yb = (lane[C2 + j], lane[S2 + j], lane[W2 + j])
            fa = lane[F1 + j]
            fb = lane[F2 + j]
            ka = lane[K1 + j]
            kb = lane[K2 + j]
            tj = lane[T + j]
            hs = lane[H + j]
            last = tj + hs >= t_max
            na, nb, ga, gb, err2 = tf_step(ya, yb, fa, fb, hs, rtol, atol, coeffs, renorm)
            ok = err2 <= 1.0
            fac = v7.vern7_factor(err2)
            fac = fac if ok or fac < 1.0 else 1.0
            hn = hs * fac
            lane[H + j] = h_max if hn > h_max else hn
            lane[OC1 + j] = ya[0]
            lane[OS1 + j] = ya[1]
            lane[OW1 + j] = ya[2]
            lane[OC2 + j] = yb[0]
            lane[OS2 + j] = yb[1]
            lane[OW2 + j] = yb[2]
            lane[OF1 + j] = fa
            lane[OF2 + j] = fb
            lane[OT + j] = tj
            lane[OH + j] = hs
            lane[OK1 + j] = ka
            lane[OK2 + j] = kb
            near = (watch1 & _near(ya[0], na[0], ya[1], na[1], ya[2], na[2], ka, hs, full_turn)) | (
                watch2 & _near(yb[0], nb[0], yb[1], nb[1], yb[2], nb[2], kb, hs, full_turn)
            )
            lane[EVENT + j] = ok & near
            lane[ENDED + j] = ok & last
            retiring |= ok & (near | last)
            lane[OK + j] = ok
            lane[C1 + j] = na[0] if ok else ya[0]
            lane[S1 + j] = na[1] if ok else ya[1]
            lane[W1 + j] = na[2] if ok else ya[2]
            lane[C2 + j] = nb[0] if ok else yb[0]
            lane[S2 + j] = nb[1] if ok else yb[1]
            lane[W2 + j] = nb[2] if ok else yb[2]
            lane[F1 + j] = ga if ok else fa
            lane[F2 + j] = gb if ok else fb
            lane[K1 + j] = ka + _passes(ya[0], na[0], ya[1], na[1]) if ok else ka
            lane[K2 + j] = kb + _passes(yb[0], nb[0], yb[1], nb[1]) if ok else kb
            lane[T + j] = tj + hs if ok else tj
        if not (retiring or counting):
            continue
        for j in range(LANES):
            i = point[j]
            if i < 0:
                continue
            if counting:
                steps[i, 0 if lane[OK + j] else 1] += 1
            done = False
            if lane[EVENT + j]:
                certain = lane[ENDED + j] or (
                    watch1
                    and _over(lane[C1 + j], lane[OS1 + j], lane[S1 + j], lane[OK1 + j], full_turn)
                )
                certain = certain or (
                    watch2
                    and _over(lane[C2 + j], lane[OS2 + j], lane[S2 + j], lane[OK2 + j], full_turn)
                )
                for field in _BATCH_FIELDS:
                    batch[field + queued] = lane[field + j]
                batched[queued] = i
                sure[queued] = certain
                queued += 1
                if queued == LANES or not certain:
                    flipped = _locate(batch, batched, sure, queued, out, coeffs, t_max, watch1,
                                      watch2, full_turn)  # fmt: skip
                    queued = 0
                    done = certain or flipped
                else:
                    done = True
            if not done and lane[ENDED + j]:
                out[i] = np.inf
                done = True
            if done:
                if taken < n:
                    _load(lane, point, j, taken, theta1, theta2, h0, coeffs)
                    taken += 1
                else:
                    point[j] = -1
                    for field in range(C1, K2 + 1, LANES):
                        lane[field + j] = 0.0
                    lane[C1 + j] = 1.0  # an idle lane at rest at the bottom
                    lane[C2 + j] = 1.0
                    active -= 1
    if queued > 0:
        _locate(batch, batched, sure, queued, out, coeffs, t_max, watch1, watch2, full_turn)


@njit(**FLAGS)
def _sine_crossing(cpoly, spoly, s_end, k, full_turn):
    # The first step fraction where s changes sign from its sign at the start, with c there of
    # the flip's sign, or -1. kernels.crossings.crossing finds where |p| first reaches an angle:
    # with p = L - sigma s (L = 2 > |s|) that is where sigma s first reaches 0 or below.
    sigma = 1.0 if spoly[0] > 0.0 else -1.0
    p = (
        _LEVEL - sigma * spoly[0], -sigma * spoly[1], -sigma * spoly[2], -sigma * spoly[3],
        -sigma * spoly[4], -sigma * spoly[5], -sigma * spoly[6], -sigma * spoly[7],
    )  # fmt: skip
    frac = crossing(p, _LEVEL - sigma * s_end, _LEVEL)
    if frac < 0.0 or not _target(dense_value(cpoly, frac), k, full_turn):
        return -1.0
    return frac


@njit(**FLAGS)
def _locate(batch, batched, sure, queued, out, coeffs, t_max, watch1, watch2, full_turn):
    # As kernels.flip_core._locate: the interpolants in one SIMD loop, then the crossings.
    for field in _BATCH_FIELDS:
        for k in range(queued, LANES):
            batch[field + k] = batch[field]
    poly = np.empty(32 * LANES)
    for k in range(LANES):
        ya = (batch[OC1 + k], batch[OS1 + k], batch[OW1 + k])
        yb = (batch[OC2 + k], batch[OS2 + k], batch[OW2 + k])
        na = (batch[C1 + k], batch[S1 + k], batch[W1 + k])
        nb = (batch[C2 + k], batch[S2 + k], batch[W2 + k])
        polys = tf_dense(ya, yb, batch[OF1 + k], batch[OF2 + k], batch[OH + k], na, nb,
                         batch[F1 + k], batch[F2 + k], coeffs)  # fmt: skip
        for q in range(4):
            for m in range(8):
                poly[(8 * q + m) * LANES + k] = polys[q][m]
    flipped = False
    for k in range(queued):
        frac = 2.0
        if watch1:
            f1 = _sine_crossing(_row8(poly, 0, k), _row8(poly, 8, k), batch[S1 + k],
                                batch[OK1 + k], full_turn)  # fmt: skip
            if f1 >= 0.0:
                frac = f1
        if watch2:
            f2 = _sine_crossing(_row8(poly, 16, k), _row8(poly, 24, k), batch[S2 + k],
                                batch[OK2 + k], full_turn)  # fmt: skip
            if 0.0 <= f2 < frac:
                frac = f2
        flipped = frac <= 1.0 and batch[OT + k] + frac * batch[OH + k] <= t_max
        if flipped:
            out[batched[k]] = batch[OT + k] + frac * batch[OH + k]
        elif sure[k]:
            out[batched[k]] = np.inf
    return flipped


@njit(inline="always", **FLAGS)
def _row8(poly, first, k):
    return (
        poly[first * LANES + k], poly[(first + 1) * LANES + k], poly[(first + 2) * LANES + k],
        poly[(first + 3) * LANES + k], poly[(first + 4) * LANES + k],
        poly[(first + 5) * LANES + k], poly[(first + 6) * LANES + k],
        poly[(first + 7) * LANES + k],
    )  # fmt: skip


@njit(**FLAGS)
def _load(lane, point, j, i, theta1, theta2, h0, coeffs):
    # Point i at rest at its starting angles; sincos is exactly odd/even (mirror symmetry).
    point[j] = i
    ca, cb, cc, cp, cq = coeffs
    s1, c1 = sincos(theta1[i])
    s2, c2 = sincos(theta2[i])
    a1, a2 = accelerations_cs(c1, s1, 0.0, c2, s2, 0.0, ca, cb, cc, cp, cq)
    lane[C1 + j] = c1
    lane[S1 + j] = s1
    lane[W1 + j] = 0.0
    lane[C2 + j] = c2
    lane[S2 + j] = s2
    lane[W2 + j] = 0.0
    lane[F1 + j] = a1
    lane[F2 + j] = a2
    lane[K1 + j] = 0.0
    lane[K2 + j] = 0.0
    lane[T + j] = 0.0
    lane[H + j] = h0


_NO_STEPS = np.empty((0, 2), dtype=np.int64)


def trigfree_flip_times(
    theta1, theta2, physics, *, t_max=25.0, pendulum="second", flip_angle=math.pi, rtol,
    atol=None, renorm=True, steps=_NO_STEPS,
):  # fmt: skip
    """Flip times (s) from rest at every (theta1, theta2) (rad): no island or mirror shortcut.

    flip_angle is pi or 2 pi (the prototype's flip test knows no other); atol defaults to rtol.
    """
    if flip_angle not in (math.pi, 2 * math.pi):
        raise ValueError(f"flip_angle: the prototype knows pi and 2 pi, got {flip_angle!r}")
    a, b = as_angles(theta1, theta2)
    out = np.empty(a.shape[0])
    tau = physics.time_scale()
    trigfree_core(
        a, b, out, physics.coefficients(), float(t_max), pendulum in ("first", "either"),
        pendulum in ("second", "either"), flip_angle != math.pi, float(rtol),
        float(rtol if atol is None else atol), 1e-2 * tau, 0.25 * tau, bool(renorm), steps,
    )  # fmt: skip
    return out
