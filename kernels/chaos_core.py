"""The jitted chaos-indicator core: state and tangent in structure-of-arrays lanes, lock step.

The design of `flip_core`: 64 trajectories, each with its own time and step, live in one
flat array at constant offsets; one branch-free sweep advances every lane by one step attempt of
`variational.variational_step` (LLVM vectorizes it), and a short scalar sweep handles the rare
events: a Benettin renormalisation (a log and a rescale of the tangent, every `renorm` s), a
turning point near the top (the flip count needs the extremum of the dense output), and a lane
reaching t_max, which is refilled at once. Every lane runs to t_max: the indicators need the whole
horizon, flipping or not. A lane's arithmetic never mixes with another's, so a point's result
does not depend on the points that share its call.
"""

import math

import numpy as np
from numba import njit

from .jit import FLAGS, PIECE
from .trig import sincos
from .variational import SYSTEM, circle_tangent, hermite, top_level, variational_step
from .verner7 import vern7_factor

_LANES = 64
_GOLDEN = 0.6180339887498949

# Offsets of the lane fields in the flat state array: the system (variational.SYSTEM order),
# its accelerations, the bookkeeping, the last step's start (O...) and the sweep's flags.
_C1, _S1, _W1, _C2, _S2, _W2, _P1, _P2, _D1, _D2, _E1, _E2, _U, _W = (k * _LANES for k in range(14))
assert len(SYSTEM) == 14
_F1, _F2, _K1, _K2, _T, _H, _L1, _L2, _COUNT, _LOG, _NEXT = (k * _LANES for k in range(14, 25))
_O1, _O2, _OQ1, _OQ2, _OF1, _OF2, _OH = (k * _LANES for k in range(25, 32))
_TURN1, _TURN2, _RENORM, _ENDED = (k * _LANES for k in range(32, 36))
_FIELDS = 36


@njit(**PIECE)
def _turning(watch, p0, p1, q0, q1, h, two_pi):
    # The angle turns round within the step (its rate changes sign) and, allowing for the
    # excursion, may reach another passage band: the count then needs the extremum.
    lo = p0 if p0 < p1 else p1
    hi = p1 if p0 < p1 else p0
    reach = h * (abs(q0) + abs(q1))
    spans = top_level(hi + reach, two_pi) != top_level(lo - reach, two_pi)
    return watch & (q0 * q1 <= 0.0) & spans


@njit(**FLAGS, no_cpython_wrapper=True)
def _passes_with_turn(p0, p1, q0, q1, a0, a1, h, two_pi):
    # Passes within a step holding one turning point: to the extremum and back from it.
    sign = 1.0 if (q0 > 0.0 or (q0 == 0.0 and q1 < 0.0)) else -1.0
    lo = 0.0
    hi = 1.0
    for _ in range(60):
        a = hi - _GOLDEN * (hi - lo)
        b = lo + _GOLDEN * (hi - lo)
        if sign * hermite(a, p0, p1, q0, q1, a0, a1, h) > sign * hermite(
            b, p0, p1, q0, q1, a0, a1, h
        ):
            hi = b
        else:
            lo = a
    top = hermite(0.5 * (lo + hi), p0, p1, q0, q1, a0, a1, h)
    # The extremum is at least as far out as either end (the search may stop just short).
    top = max(top, p0, p1) if sign > 0 else min(top, p0, p1)
    k0 = top_level(p0, two_pi)
    kt = top_level(top, two_pi)
    return abs(kt - k0) + abs(top_level(p1, two_pi) - kt)


@njit(nogil=True, **FLAGS)
def chaos_core(
    theta1, theta2, lyapunov, megno, flips, coeffs, t_max, watch1, watch2, two_pi, rtol, atol,
    h0, h_max, tau, renorm,
):  # fmt: skip
    """Integrate state and tangent of every start to t_max (s) and write the indicators.

    lyapunov[i]: maximal finite-time Lyapunov exponent (1/s); megno[i]: <Y>(t_max);
    flips[i]: passes of the watched angle(s) over the flip angle (pi, or 2 pi if `two_pi`).
    """
    tau2 = tau * tau
    weight1 = 1.0 if watch1 else 0.0
    weight2 = 1.0 if watch2 else 0.0
    n = theta1.shape[0]
    lane = np.zeros(_FIELDS * _LANES)
    point = np.full(_LANES, -1, dtype=np.int64)

    # The first points fill the lanes in order (point j in lane j: one compiled `_load`, where
    # a count starting at the literal 0 would type a second one).
    taken = min(n, _LANES)
    active = taken
    for j in range(taken):
        _load(lane, point, j, j, theta1, theta2, h0, renorm, two_pi, coeffs)

    while active > 0:
        # Vectorized sweep: one step attempt for every lane.
        for j in range(_LANES):
            tj = lane[_T + j]
            remaining = t_max - tj
            last = lane[_H + j] >= remaining
            hs = remaining if last else lane[_H + j]
            y = (
                lane[_C1 + j], lane[_S1 + j], lane[_W1 + j], lane[_C2 + j], lane[_S2 + j],
                lane[_W2 + j], lane[_P1 + j], lane[_P2 + j], lane[_D1 + j], lane[_D2 + j],
                lane[_E1 + j], lane[_E2 + j], lane[_U + j], lane[_W + j],
            )  # fmt: skip
            f1 = lane[_F1 + j]
            f2 = lane[_F2 + j]
            x, g1, g2, q1, q2, err2 = variational_step(
                tj, y, f1, f2, lane[_K1 + j], lane[_K2 + j], hs, rtol, atol, tau2, coeffs
            )
            ok = err2 <= 1.0
            fac = vern7_factor(err2)
            fac = fac if ok or fac < 1.0 else 1.0  # never grow right after a rejection
            hn = hs * fac
            lane[_H + j] = h_max if hn > h_max else hn
            a1, a2, w1, w2 = y[6], y[7], y[2], y[5]
            n1, n2, m1, m2 = x[6], x[7], x[2], x[5]
            lane[_O1 + j] = a1
            lane[_O2 + j] = a2
            lane[_OQ1 + j] = w1
            lane[_OQ2 + j] = w2
            lane[_OF1 + j] = f1
            lane[_OF2 + j] = f2
            lane[_OH + j] = hs
            turn1 = ok & _turning(watch1, a1, n1, w1, m1, hs, two_pi)
            turn2 = ok & _turning(watch2, a2, n2, w2, m2, hs, two_pi)
            lane[_TURN1 + j] = turn1
            lane[_TURN2 + j] = turn2
            # Passes without a turning point: the change of band; a turning lane's are counted
            # in the scalar sweep.
            k1 = top_level(n1, two_pi)
            k2 = top_level(n2, two_pi)
            step1 = 0.0 if turn1 else abs(k1 - lane[_L1 + j])
            step2 = 0.0 if turn2 else abs(k2 - lane[_L2 + j])
            lane[_COUNT + j] += (weight1 * step1 + weight2 * step2) if ok else 0.0
            lane[_L1 + j] = k1 if ok else lane[_L1 + j]
            lane[_L2 + j] = k2 if ok else lane[_L2 + j]
            t_new = (t_max if last else tj + hs) if ok else tj
            lane[_RENORM + j] = ok & (t_new >= lane[_NEXT + j])
            lane[_ENDED + j] = ok & last
            lane[_T + j] = t_new
            for field in range(14):  # the system, at constant offsets
                lane[field * _LANES + j] = x[field] if ok else y[field]
            lane[_F1 + j] = g1 if ok else f1
            lane[_F2 + j] = g2 if ok else f2
            lane[_K1 + j] = q1 if ok else lane[_K1 + j]
            lane[_K2 + j] = q2 if ok else lane[_K2 + j]
        # Scalar sweep: rare events, retire and refill.
        for j in range(_LANES):
            i = point[j]
            if i < 0:
                continue
            h = lane[_OH + j]
            if lane[_TURN1 + j]:
                lane[_COUNT + j] += _passes_with_turn(
                    lane[_O1 + j], lane[_P1 + j], lane[_OQ1 + j], lane[_W1 + j],
                    lane[_OF1 + j], lane[_F1 + j], h, two_pi,
                )  # fmt: skip
            if lane[_TURN2 + j]:
                lane[_COUNT + j] += _passes_with_turn(
                    lane[_O2 + j], lane[_P2 + j], lane[_OQ2 + j], lane[_W2 + j],
                    lane[_OF2 + j], lane[_F2 + j], h, two_pi,
                )  # fmt: skip
            if lane[_RENORM + j] or lane[_ENDED + j]:
                # Benettin: fold |delta| into the log sum (double precision) and rescale delta
                # (and its acceleration, linear in delta) to unit length.
                norm = math.sqrt(
                    lane[_D1 + j] ** 2 + lane[_D2 + j] ** 2
                    + tau2 * (lane[_E1 + j] ** 2 + lane[_E2 + j] ** 2)
                )  # fmt: skip
                lane[_LOG + j] += math.log(norm)
                for field in (_D1, _D2, _E1, _E2, _K1, _K2):
                    lane[field + j] /= norm
                while lane[_NEXT + j] <= lane[_T + j]:
                    lane[_NEXT + j] += renorm
            if lane[_ENDED + j]:
                lyapunov[i] = lane[_LOG + j] / t_max
                megno[i] = lane[_W + j] / t_max
                flips[i] = lane[_COUNT + j]
                if taken < n:
                    _load(lane, point, j, taken, theta1, theta2, h0, renorm, two_pi, coeffs)
                    taken += 1
                else:
                    point[j] = -1
                    for field in range(0, _NEXT + 1, _LANES):
                        lane[field + j] = 0.0
                    lane[_T + j] = t_max  # an idle lane takes zero-length steps
                    lane[_C1 + j] = 1.0  # on the unit circle
                    lane[_C2 + j] = 1.0
                    lane[_D1 + j] = 1.0  # and keeps a non-zero tangent (no 0/0)
                    active -= 1


@njit(**FLAGS, no_cpython_wrapper=True)
def _load(lane, point, j, i, theta1, theta2, h0, renorm, two_pi, coeffs):
    # A fresh point in lane j: at rest at its starting angles, time 0, the first trial step, and
    # the unit tangent (1, 1, 0, 0) / sqrt(2): a perturbation of both starting angles.
    d = 1.0 / math.sqrt(2.0)
    s1, c1 = sincos(theta1[i])
    s2, c2 = sincos(theta2[i])
    a1, a2, k1, k2 = circle_tangent(c1, s1, 0.0, c2, s2, 0.0, d, d, 0.0, 0.0, coeffs)
    for field in range(0, _FIELDS * _LANES, _LANES):
        lane[field + j] = 0.0
    lane[_C1 + j] = c1
    lane[_S1 + j] = s1
    lane[_C2 + j] = c2
    lane[_S2 + j] = s2
    lane[_P1 + j] = theta1[i]
    lane[_P2 + j] = theta2[i]
    lane[_F1 + j] = a1
    lane[_F2 + j] = a2
    lane[_D1 + j] = d
    lane[_D2 + j] = d
    lane[_K1 + j] = k1
    lane[_K2 + j] = k2
    lane[_H + j] = h0
    lane[_L1 + j] = top_level(theta1[i], two_pi)
    lane[_L2 + j] = top_level(theta2[i], two_pi)
    lane[_NEXT + j] = renorm
    point[j] = i
