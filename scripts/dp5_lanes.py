"""The baseline for scripts/bench_kernel.py: kernel 2.0.0's flip-time lanes with DP5(4), verbatim.

A copy of kernels/flip_core.py as it was before Verner's 7(6) pair replaced Dormand-Prince 5(4)
(kernel 2.1.0), so that the benchmark measures the old kernel against the new in the same run,
with the new kernel's step counter (`steps`) added. Its DP5 step is still
kernels/integrators.py's; its quintic Hermite interpolant, once integrators.dense_angle, is
the variational lanes' (`variational.hermite`), since kernel 2.2.0 locates flips on Verner's.
The original text:

The jitted flip-time core: structure-of-arrays lanes advanced in lock step.

Each of LANES lanes holds one trajectory with its own time and step size. One sweep advances every
lane by one DP5 step attempt in a single branch-free loop that LLVM vectorizes; a short scalar
sweep then retires lanes whose pendulum flipped (locating the crossing on the dense output) or
whose accepted step reached t_max, and refills them at once from the remaining points, so no lane
idles on early flippers. A lane's arithmetic never mixes with another's, so a point's result does
not depend on which points share the call
(tests/test_flips.py::test_result_is_independent_of_batch).

The last step is not clipped to land on t_max: a flip is decided on the in-step interpolant
(at or before t_max, or not yet), and a lane that ends keeps the state its last step started
from. A run to a later t_max from that state (`start`) takes the same steps as one long run, so
extending a map is exact (tests/test_flips.py::test_continuing_equals_one_long_run).
"""

import numpy as np
from numba import njit

from kernels.dynamics import accelerations
from kernels.integrators import dp5_step, step_factor
from kernels.jit import FLAGS
from kernels.variational import hermite as dense_angle  # 2.0.0's integrators.dense_angle

LANES = 64
_SAMPLES = 16  # dense-output samples per step when looking for a crossing
_GOLDEN = 0.6180339887498949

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


@njit(**FLAGS)
def _excess(s, p0, p1, q0, q1, a0, a1, h, angle):
    return abs(dense_angle(s, p0, p1, q0, q1, a0, a1, h)) - angle


@njit(**FLAGS)
def _bisect(lo, hi, p0, p1, q0, q1, a0, a1, h, angle):
    # Invariant: excess(lo) < 0 <= excess(hi); 60 halvings reach the limit of float64.
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        if _excess(mid, p0, p1, q0, q1, a0, a1, h, angle) >= 0.0:
            hi = mid
        else:
            lo = mid
    return hi


@njit(**FLAGS)
def crossing(p0, p1, q0, q1, a0, a1, h, angle):
    """First s in (0, 1] where |angle(s)| reaches `angle` within a step, or -1.0 if none.

    Scans the dense output, so a pendulum that pokes over the top and back inside one step is
    caught too (PHYSICS.md's first trap); tests/test_flips.py::test_grazing_flip_inside_a_step.
    """
    prev = 0.0
    best_s = 0.0
    best_e = -np.inf
    for k in range(1, _SAMPLES + 1):
        s = k / _SAMPLES
        e = abs(p1) - angle if k == _SAMPLES else _excess(s, p0, p1, q0, q1, a0, a1, h, angle)
        if e >= 0.0:
            return _bisect(prev, s, p0, p1, q0, q1, a0, a1, h, angle)
        if e > best_e:
            best_e = e
            best_s = s
        prev = s
    if best_s >= 1.0:
        return -1.0
    # No sample is over: refine the highest interior sample by golden-section search.
    lo = best_s - 1.0 / _SAMPLES
    hi = best_s + 1.0 / _SAMPLES
    for _ in range(50):
        a = hi - _GOLDEN * (hi - lo)
        b = lo + _GOLDEN * (hi - lo)
        if _excess(a, p0, p1, q0, q1, a0, a1, h, angle) > _excess(
            b, p0, p1, q0, q1, a0, a1, h, angle
        ):
            hi = b
        else:
            lo = a
    top = 0.5 * (lo + hi)
    if _excess(top, p0, p1, q0, q1, a0, a1, h, angle) >= 0.0:
        return _bisect(best_s - 1.0 / _SAMPLES, top, p0, p1, q0, q1, a0, a1, h, angle)
    return -1.0


@njit(**FLAGS)
def _near(p0, p1, q0, q1, h, angle):
    # True when the angle may reach `angle` during the step: it ends over, or it turns round
    # (omega changes sign) close enough to the top that the turning point could be over it.
    a0 = abs(p0)
    a1 = abs(p1)
    top = a0 if a0 > a1 else a1
    return (a1 >= angle) | ((q0 * q1 <= 0.0) & (top + h * (abs(q0) + abs(q1)) >= angle))


@njit(nogil=True, **FLAGS)
def dp5_flip_times_core(
    theta1, theta2, out, state_out, start, coeffs, t_max, watch1, watch2, angle, rtol, atol, h0,
    h_max, steps,
):  # fmt: skip
    """Write into out[i] the first time |theta_k| reaches `angle` (watched k), or inf by t_max.

    theta1, theta2: starting angles in rad (at rest); t_max, h0, h_max in s. state_out[i] gets
    the state (STATE_FIELDS) at the start of point i's last accepted step. `start`, if it has
    rows, holds one such state per point to go on from instead of from rest.
    """
    ca, cb, cc, cp, cq = coeffs
    n = theta1.shape[0]
    # All lane fields live in one flat array at constant offsets: with a single base pointer
    # LLVM proves the lane loop free of aliasing and vectorizes it (separate arrays defeat it).
    lane = np.zeros(_FIELDS * LANES)
    point = np.full(LANES, -1, dtype=np.int64)

    counting = steps.shape[0] > 0
    taken = 0
    active = 0
    for j in range(LANES):
        if taken < n:
            _load(lane, point, j, taken, theta1, theta2, start, h0, coeffs)
            taken += 1
            active += 1

    while active > 0:
        # Vectorized sweep: one step attempt for every lane.
        for j in range(LANES):
            a1 = lane[P1 + j]
            a2 = lane[P2 + j]
            w1 = lane[Q1 + j]
            w2 = lane[Q2 + j]
            tj = lane[T + j]
            hs = lane[H + j]
            last = tj + hs >= t_max
            n1, n2, m1, m2, g1, g2, err2 = dp5_step(
                a1, a2, w1, w2, lane[F1 + j], lane[F2 + j], hs, rtol, atol, ca, cb, cc, cp, cq
            )
            ok = err2 <= 1.0
            fac = step_factor(err2)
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
            lane[OK + j] = ok
            lane[P1 + j] = n1 if ok else a1
            lane[P2 + j] = n2 if ok else a2
            lane[Q1 + j] = m1 if ok else w1
            lane[Q2 + j] = m2 if ok else w2
            lane[F1 + j] = g1 if ok else lane[F1 + j]
            lane[F2 + j] = g2 if ok else lane[F2 + j]
            lane[T + j] = tj + hs if ok else tj
        # Scalar sweep: retire and refill.
        for j in range(LANES):
            i = point[j]
            if i < 0:
                continue
            if counting:
                steps[i, 0 if lane[OK + j] else 1] += 1
            done = False
            if lane[EVENT + j]:
                frac = 2.0  # fraction of the step at the earliest flip; > 1: none
                h = lane[OH + j]
                if watch1:
                    s1 = crossing(
                        lane[O1 + j], lane[P1 + j], lane[OQ1 + j], lane[Q1 + j],
                        lane[OF1 + j], lane[F1 + j], h, angle,
                    )  # fmt: skip
                    if s1 >= 0.0:
                        frac = s1
                if watch2:
                    s2 = crossing(
                        lane[O2 + j], lane[P2 + j], lane[OQ2 + j], lane[Q2 + j],
                        lane[OF2 + j], lane[F2 + j], h, angle,
                    )  # fmt: skip
                    if 0.0 <= s2 < frac:
                        frac = s2
                # A crossing past t_max inside the last step is not a flip by t_max.
                if frac <= 1.0 and lane[OT + j] + frac * h <= t_max:
                    out[i] = lane[OT + j] + frac * h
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
