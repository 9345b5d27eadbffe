"""The jitted flip-time core: structure-of-arrays lanes advanced in lock step.

Each of LANES lanes holds one trajectory with its own time and step size. One sweep advances every
lane by one Verner 7(6) step attempt (`verner7`) in a single branch-free loop that LLVM
vectorizes; a short scalar sweep then retires lanes whose pendulum flipped (locating the crossing
on Verner's interpolant, `dense_output`) or whose accepted step reached t_max, and refills
them at once from the remaining points, so no lane idles on early flippers. A lane's arithmetic
never mixes with another's, so a point's result does not depend on which points share the call
(tests/test_flips.py::test_result_is_independent_of_batch).

The last step is not clipped to land on t_max: a flip is decided on the in-step interpolant
(at or before t_max, or not yet), and a lane that ends keeps the state its last step started
from. A run to a later t_max from that state (`start`) takes the same steps as one long run, so
extending a map is exact (tests/test_flips.py::test_continuing_equals_one_long_run).
"""

import numpy as np
from numba import njit

from .crossings import crossing
from .dense_output import vern7_dense
from .dynamics import accelerations
from .jit import FLAGS, INLINE
from .verner7 import vern7_factor, vern7_step

LANES = 64

# Offsets of the lane fields in the flat state array.
P1 = 0 * LANES
P2 = 1 * LANES
Q1 = 2 * LANES
Q2 = 3 * LANES
F1 = 4 * LANES
F2 = 5 * LANES
T = 6 * LANES
H = 7 * LANES
O1 = 8 * LANES
O2 = 9 * LANES
OQ1 = 10 * LANES
OQ2 = 11 * LANES
OT = 12 * LANES
OH = 13 * LANES
OF1 = 14 * LANES
OF2 = 15 * LANES
EVENT = 16 * LANES
ENDED = 17 * LANES
OK = 18 * LANES
_FIELDS = 19

# The columns of a saved state (`state_out`, `start`): what a lane needs to go on exactly.
STATE_FIELDS = ("t", "h", "theta1", "theta2", "omega1", "omega2", "alpha1", "alpha2")
_STATE_OFFSETS = (T, H, P1, P2, Q1, Q2, F1, F2)  # the lane field of each column, in order
_OLD_OFFSETS = (OT, OH, O1, O2, OQ1, OQ2, OF1, OF2)  # the same at the last step's start
# What locating a step's flip needs: the step's start, its end and its length.
_BATCH_FIELDS = (P1, P2, Q1, Q2, F1, F2, O1, O2, OQ1, OQ2, OT, OH, OF1, OF2)


@njit(**INLINE)
def _near(p0, p1, q0, q1, h, angle):
    # True when the angle may reach `angle` during the step: it ends over, or it turns round
    # (omega changes sign) close enough to the top that the turning point could be over it.
    a0 = abs(p0)
    a1 = abs(p1)
    top = a0 if a0 > a1 else a1
    return (a1 >= angle) | ((q0 * q1 <= 0.0) & (top + h * (abs(q0) + abs(q1)) >= angle))


@njit(nogil=True, **FLAGS)
def flip_times_core(
    theta1, theta2, out, state_out, start, coeffs, t_max, watch1, watch2, angle, rtol, atol, h0,
    h_max, steps,
):  # fmt: skip
    """Write into out[i] the first time |theta_k| reaches `angle` (watched k), or inf by t_max.

    theta1, theta2: starting angles in rad (at rest); t_max, h0, h_max in s. state_out[i] gets
    the state (STATE_FIELDS) at the start of point i's last accepted step. `start`, if it has
    rows, holds one such state per point to go on from instead of from rest. `steps`, if it has
    rows, gets per point its accepted and rejected step attempts (the benchmark's count; times
    RHS evaluations per attempt, verner7.EVALUATIONS, its RHS count): one predictable branch in
    the scalar sweep, none in the vector loop.
    """
    ca, cb, cc, cp, cq = coeffs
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
            a1 = lane[P1 + j]
            a2 = lane[P2 + j]
            w1 = lane[Q1 + j]
            w2 = lane[Q2 + j]
            tj = lane[T + j]
            hs = lane[H + j]
            last = tj + hs >= t_max
            n1, n2, m1, m2, g1, g2, err2 = vern7_step(
                a1, a2, w1, w2, lane[F1 + j], lane[F2 + j], hs, rtol, atol, ca, cb, cc, cp, cq
            )
            ok = err2 <= 1.0
            fac = vern7_factor(err2)
            fac = fac if ok or fac < 1.0 else 1.0  # never grow right after a rejection
            hn = hs * fac
            lane[H + j] = h_max if hn > h_max else hn
            lane[O1 + j] = a1
            lane[O2 + j] = a2
            lane[OQ1 + j] = w1
            lane[OQ2 + j] = w2
            lane[OT + j] = tj
            lane[OH + j] = hs
            lane[OF1 + j] = lane[F1 + j]
            lane[OF2 + j] = lane[F2 + j]
            near = (watch1 & _near(a1, n1, w1, m1, hs, angle)) | (
                watch2 & _near(a2, n2, w2, m2, hs, angle)
            )
            lane[EVENT + j] = ok & near
            lane[ENDED + j] = ok & last
            retiring |= ok & (near | last)
            lane[OK + j] = ok
            lane[P1 + j] = n1 if ok else a1
            lane[P2 + j] = n2 if ok else a2
            lane[Q1 + j] = m1 if ok else w1
            lane[Q2 + j] = m2 if ok else w2
            lane[F1 + j] = g1 if ok else lane[F1 + j]
            lane[F2 + j] = g2 if ok else lane[F2 + j]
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
                certain = lane[ENDED + j] or (watch1 and abs(lane[P1 + j]) >= angle)
                certain = certain or (watch2 and abs(lane[P2 + j]) >= angle)
                for field in _BATCH_FIELDS:
                    batch[field + queued] = lane[field + j]
                batched[queued] = i
                sure[queued] = certain
                queued += 1
                if queued == LANES or not certain:
                    flipped = _locate(batch, batched, sure, queued, out, coeffs, t_max, watch1,
                                      watch2, angle)  # fmt: skip
                    queued = 0
                    done = certain or flipped
                else:
                    done = True
            if not done and lane[ENDED + j]:
                out[i] = np.inf
                done = True
            if done:
                for k in range(len(_OLD_OFFSETS)):
                    state_out[i, k] = lane[_OLD_OFFSETS[k] + j]
                if taken < n:
                    _load(lane, point, j, taken, theta1, theta2, start, h0, coeffs)
                    taken += 1
                else:
                    point[j] = -1
                    for field in range(P1, H + 1, LANES):
                        lane[field + j] = 0.0
                    active -= 1
    if queued > 0:
        _locate(batch, batched, sure, queued, out, coeffs, t_max, watch1, watch2, angle)


@njit(**FLAGS)
def _locate(batch, batched, sure, queued, out, coeffs, t_max, watch1, watch2, angle):
    """Locate the flips of the `queued` steps in `batch` (lane layout); True if the last flipped.

    Writes out[batched[k]]: the flip time, or inf for a step that certainly ended its point
    (`sure`) without a flip by t_max. Every step goes through the same vector loop (the unused
    slots repeat the first), so a point's flip time never depends on its batch.
    """
    ca, cb, cc, cp, cq = coeffs
    for field in _BATCH_FIELDS:
        for k in range(queued, LANES):
            batch[field + k] = batch[field]
    poly = np.empty(16 * LANES)
    for k in range(LANES):
        c1, c2 = vern7_dense(
            batch[O1 + k], batch[O2 + k], batch[OQ1 + k], batch[OQ2 + k], batch[OF1 + k],
            batch[OF2 + k], batch[OH + k], batch[P1 + k], batch[P2 + k], batch[Q1 + k],
            batch[Q2 + k], batch[F1 + k], batch[F2 + k], ca, cb, cc, cp, cq,
        )  # fmt: skip
        for m in range(8):
            poly[m * LANES + k] = c1[m]
            poly[(8 + m) * LANES + k] = c2[m]
    flipped = False
    for k in range(queued):
        frac = 2.0  # fraction of the step at the earliest flip; > 1: none
        if watch1:
            s1 = crossing(_coefficients(poly, 0, k), batch[P1 + k], angle)
            if s1 >= 0.0:
                frac = s1
        if watch2:
            s2 = crossing(_coefficients(poly, 8, k), batch[P2 + k], angle)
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
    # angles, time 0, the first trial step.
    point[j] = i
    if start.shape[0] > 0:
        for k in range(len(_STATE_OFFSETS)):
            lane[_STATE_OFFSETS[k] + j] = start[i, k]
        return
    ca, cb, cc, cp, cq = coeffs
    a1, a2 = accelerations(theta1[i], theta2[i], 0.0, 0.0, ca, cb, cc, cp, cq)
    lane[P1 + j] = theta1[i]
    lane[P2 + j] = theta2[i]
    lane[Q1 + j] = 0.0
    lane[Q2 + j] = 0.0
    lane[F1 + j] = a1
    lane[F2 + j] = a2
    lane[T + j] = 0.0
    lane[H + j] = h0
