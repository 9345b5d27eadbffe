"""The jitted flip-time core: structure-of-arrays lanes advanced in lock step.

Each of LANES lanes holds one trajectory with its own time and step size, each arm as
(cos theta, sin theta, omega) with its passages over the top (kernels/state.py): no trig in the
step. One sweep advances every lane by one Verner 7(6) step attempt (`verner7`) in a single
branch-free loop that LLVM vectorizes; a short scalar sweep then retires lanes whose pendulum
flipped (locating the crossing on Verner's interpolant, `dense_output`, `crossings`) or whose
accepted step reached t_max, and refills them at once from the remaining points, so no lane
idles on early flippers. A lane's arithmetic never mixes with another's, so a point's result
does not depend on which points share the call
(tests/test_flips.py::test_result_is_independent_of_batch). Every operation is odd or even in
the sines and rates, so the mirror start gives the same flip time bit for bit
(tests/test_flips.py::test_mirror_symmetry_is_bit_exact).

The last step is not clipped to land on t_max: a flip is decided on the in-step interpolant
(at or before t_max, or not yet), and a lane that ends keeps the state its last step started
from. A run to a later t_max from that state (`start`) takes the same steps as one long run, so
extending a map is exact (tests/test_flips.py::test_continuing_equals_one_long_run).
"""

import numpy as np
from numba import njit

from .crossings import near_flip, past_flip, sine_crossing, top_passes
from .dense_output import vern7_dense
from .dynamics import circle_accelerations
from .jit import FLAGS, INLINE
from .state import STATE_FIELDS
from .trig import sincos
from .verner7 import vern7_factor, vern7_step

LANES = 64

# Offsets of the lane fields in the flat state array: the state, the same at the last step's
# start (O...), and the sweep's flags.
C1, S1, W1, C2, S2, W2, F1, F2, T, H, K1, K2 = (k * LANES for k in range(12))
OC1, OS1, OW1, OC2, OS2, OW2, OF1, OF2, OT, OH, OK1, OK2 = (k * LANES for k in range(12, 24))
EVENT, ENDED, OK = (k * LANES for k in range(24, 27))
_FIELDS = 27

# The lane field of the columns of a saved state (`state_out`, `start`; STATE_FIELDS order) that
# are lane fields, all but the angles (columns 2, 3: `_save`, `_load`).
_STATE_OFFSETS = (T, H, -1, -1, W1, W2, F1, F2, C1, S1, C2, S2)
_OLD_OFFSETS = (OT, OH, -1, -1, OW1, OW2, OF1, OF2, OC1, OS1, OC2, OS2)
assert len(_STATE_OFFSETS) == len(STATE_FIELDS)
_TWO_PI = 2.0 * np.pi
# What locating a step's flip needs: the step's start, its end and its length.
_BATCH_FIELDS = (C1, S1, W1, C2, S2, W2, F1, F2, OC1, OS1, OW1, OC2, OS2, OW2, OF1, OF2, OT, OH,
                 OK1, OK2)  # fmt: skip


@njit(nogil=True, **FLAGS)
def flip_times_core(
    theta1, theta2, out, state_out, start, coeffs, t_max, watch1, watch2, angle, rtol, atol, h0,
    h_max, steps,
):  # fmt: skip
    """Write into out[i] the first time |theta_k| reaches `angle` (watched k), or inf by t_max.

    theta1, theta2: starting angles in rad (at rest); `angle` pi or 2 pi (rad; the wrapper
    checks); t_max, h0, h_max in s. state_out[i] gets the state (STATE_FIELDS) at the start of
    point i's last accepted step. `start`, if it has rows, holds one such state per point to go
    on from instead of from rest. `steps`, if it has rows, gets per point its accepted and
    rejected step attempts (the benchmark's count; times RHS evaluations per attempt,
    verner7.EVALUATIONS, its RHS count): one predictable branch in the scalar sweep, none in
    the vector loop.
    """
    full_turn = angle > 4.0  # 2 pi, not pi
    n = theta1.shape[0]
    # All lane fields live in one flat array at constant offsets: with a single base pointer
    # LLVM proves the lane loop free of aliasing and vectorizes it (separate arrays defeat it).
    lane = np.zeros(_FIELDS * LANES)
    point = np.full(LANES, -1, dtype=np.int64)

    counting = steps.shape[0] > 0
    batch = np.zeros(_FIELDS * LANES)  # steps whose flips are to be located, lane layout
    batched = np.zeros(LANES, dtype=np.int64)  # their points
    sure = np.zeros(LANES, dtype=np.bool_)  # whether each step ended its point
    queued = 0
    taken = 0
    active = 0
    for j in range(LANES):
        if taken < n:
            _load(lane, point, j, taken, theta1, theta2, start, h0, coeffs)
            taken += 1
            active += 1

    while active > 0:
        # Vectorized sweep: one step attempt for every lane.
        retiring = False  # whether any lane has an event or ended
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
            na, nb, ga, gb, err2 = vern7_step(ya, yb, fa, fb, hs, rtol, atol, coeffs)
            ok = err2 <= 1.0
            fac = vern7_factor(err2)
            fac = fac if ok or fac < 1.0 else 1.0  # never grow right after a rejection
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
            near1 = near_flip(ya[0], na[0], ya[1], na[1], ya[2], na[2], ka, hs, full_turn)
            near2 = near_flip(yb[0], nb[0], yb[1], nb[1], yb[2], nb[2], kb, hs, full_turn)
            near = (watch1 & near1) | (watch2 & near2)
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
            lane[K1 + j] = ka + top_passes(ya[0], na[0], ya[1], na[1]) if ok else ka
            lane[K2 + j] = kb + top_passes(yb[0], nb[0], yb[1], nb[1]) if ok else kb
            lane[T + j] = tj + hs if ok else tj
        # Scalar sweep: retire and refill. A step where the pendulum may have flipped goes to the
        # batch of steps to locate (`_locate`, SIMD over the batch); one that certainly ends the
        # point (it ends over the angle, or it is the last) retires at once and is located when
        # the batch is full, one that may not (a turn near the top) has the batch located now.
        if not (retiring or counting):
            continue  # most sweeps (three in four on the seed map): nothing to retire
        for j in range(LANES):
            i = point[j]
            if i < 0:
                continue
            if counting:
                steps[i, 0 if lane[OK + j] else 1] += 1
            done = False
            if lane[EVENT + j]:
                past1 = past_flip(lane[C1 + j], lane[OS1 + j], lane[S1 + j], lane[OK1 + j],
                                  full_turn)  # fmt: skip
                past2 = past_flip(lane[C2 + j], lane[OS2 + j], lane[S2 + j], lane[OK2 + j],
                                  full_turn)  # fmt: skip
                certain = lane[ENDED + j] or (watch1 and past1) or (watch2 and past2)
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
                _save(lane, j, state_out, i)
                if taken < n:
                    _load(lane, point, j, taken, theta1, theta2, start, h0, coeffs)
                    taken += 1
                else:
                    point[j] = -1
                    for field in range(C1, K2 + 1, LANES):
                        lane[field + j] = 0.0
                    lane[C1 + j] = 1.0  # an idle lane hangs at rest
                    lane[C2 + j] = 1.0
                    active -= 1
    if queued > 0:
        _locate(batch, batched, sure, queued, out, coeffs, t_max, watch1, watch2, full_turn)


@njit(**FLAGS)
def _locate(batch, batched, sure, queued, out, coeffs, t_max, watch1, watch2, full_turn):
    """Locate the flips of the `queued` steps in `batch` (lane layout); True if the last flipped.

    Writes out[batched[k]]: the flip time, or inf for a step that certainly ended its point
    (`sure`) without a flip by t_max. Every step goes through the same vector loop (the unused
    slots repeat the first), so a point's flip time never depends on its batch.
    """
    for field in _BATCH_FIELDS:
        for k in range(queued, LANES):
            batch[field + k] = batch[field]
    poly = np.empty(32 * LANES)
    for k in range(LANES):
        ya = (batch[OC1 + k], batch[OS1 + k], batch[OW1 + k])
        yb = (batch[OC2 + k], batch[OS2 + k], batch[OW2 + k])
        na = (batch[C1 + k], batch[S1 + k], batch[W1 + k])
        nb = (batch[C2 + k], batch[S2 + k], batch[W2 + k])
        polys = vern7_dense(ya, yb, batch[OF1 + k], batch[OF2 + k], batch[OH + k], na, nb,
                            batch[F1 + k], batch[F2 + k], coeffs)  # fmt: skip
        for q in range(4):
            for m in range(8):
                poly[(8 * q + m) * LANES + k] = polys[q][m]
    flipped = False
    for k in range(queued):
        frac = 2.0  # fraction of the step at the earliest flip; > 1: none
        if watch1:
            s1 = sine_crossing(_coefficients(poly, 0, k), _coefficients(poly, 8, k),
                               batch[S1 + k], batch[OK1 + k], full_turn)  # fmt: skip
            if s1 >= 0.0:
                frac = s1
        if watch2:
            s2 = sine_crossing(_coefficients(poly, 16, k), _coefficients(poly, 24, k),
                               batch[S2 + k], batch[OK2 + k], full_turn)  # fmt: skip
            if 0.0 <= s2 < frac:
                frac = s2
        # A crossing past t_max inside the last step is not a flip by t_max.
        flipped = frac <= 1.0 and batch[OT + k] + frac * batch[OH + k] <= t_max
        if flipped:
            out[batched[k]] = batch[OT + k] + frac * batch[OH + k]
        elif sure[k]:
            out[batched[k]] = np.inf
    return flipped


@njit(**INLINE)
def _coefficients(poly, first, k):
    # The 8 coefficients of one interpolant of slot k, from row `first` of poly.
    return (
        poly[first * LANES + k], poly[(first + 1) * LANES + k], poly[(first + 2) * LANES + k],
        poly[(first + 3) * LANES + k], poly[(first + 4) * LANES + k],
        poly[(first + 5) * LANES + k], poly[(first + 6) * LANES + k],
        poly[(first + 7) * LANES + k],
    )  # fmt: skip


@njit(**FLAGS)
def _load(lane, point, j, i, theta1, theta2, start, h0, coeffs):
    # Point i in lane j: from its saved state if there is one, else at rest at its starting
    # angles, time 0, the first trial step. sincos is exactly odd and even (mirror symmetry);
    # a start beyond +-pi has passed the top round(theta / 2 pi) times, net.
    point[j] = i
    if start.shape[0] > 0:
        for k in range(len(_STATE_OFFSETS)):
            if _STATE_OFFSETS[k] >= 0:
                lane[_STATE_OFFSETS[k] + j] = start[i, k]
        # The turns back from the angles, exactly: whole numbers, the angles good to ~1e-15.
        lane[K1 + j] = np.rint((start[i, 2] - np.arctan2(start[i, 9], start[i, 8])) / _TWO_PI)
        lane[K2 + j] = np.rint((start[i, 3] - np.arctan2(start[i, 11], start[i, 10])) / _TWO_PI)
        return
    s1, c1 = sincos(theta1[i])
    s2, c2 = sincos(theta2[i])
    a1, a2 = circle_accelerations(c1, s1, 0.0, c2, s2, 0.0, coeffs)
    lane[C1 + j] = c1
    lane[S1 + j] = s1
    lane[W1 + j] = 0.0
    lane[C2 + j] = c2
    lane[S2 + j] = s2
    lane[W2 + j] = 0.0
    lane[F1 + j] = a1
    lane[F2 + j] = a2
    lane[K1 + j] = np.rint(theta1[i] / _TWO_PI)
    lane[K2 + j] = np.rint(theta2[i] / _TWO_PI)
    lane[T + j] = 0.0
    lane[H + j] = h0


@njit(**FLAGS)
def _save(lane, j, state_out, i):
    # Lane j's state at its last step's start into row i, the angles never wrapped: atan2 is
    # odd in its first argument, so the mirror start's row is this one's mirror to the bit.
    for k in range(len(_OLD_OFFSETS)):
        if _OLD_OFFSETS[k] >= 0:
            state_out[i, k] = lane[_OLD_OFFSETS[k] + j]
    state_out[i, 2] = np.arctan2(lane[OS1 + j], lane[OC1 + j]) + _TWO_PI * lane[OK1 + j]
    state_out[i, 3] = np.arctan2(lane[OS2 + j], lane[OC2 + j]) + _TWO_PI * lane[OK2 + j]
