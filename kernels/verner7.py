"""Verner's "most efficient" 7(6) pair on each arm's (cos, sin, omega), one step on scalars.

Verner's pair RKV76.IIa.Efficient (his coefficient file RKV76.IIa.Efficient.00001675585.081206;
10 stages, not FSAL; OrdinaryDiffEq's `Vern7`); the stage matrix and weights are typed in from
the published 40-digit values (as jacobwilliams/rklib's rkv76e lists them; the same strings are
in scripts/rk_tableaus.py, where scripts/rk_lanes.py checks every
order condition in exact arithmetic, and tests/test_verner7.py that these constants are those
values rounded once). The 7th-order solution is propagated; the difference with the embedded
6th-order one is the error estimate.

The state of an arm is y = (c, s, w) = (cos theta, sin theta, omega), with c' = -s w, s' = c w
and w' from dynamics.circle_accelerations: no sine or cosine in the step (kernel 2.3.0; the
evaluation is docs/explanation/trig-free.md). What that changes against integrating theta:

- the error norm takes, per arm, the tangential component c e_s - s e_c of the (c, s) error (the
  angle's error, to first order) scaled by atol + rtol (a unit vector's size), and the rate's as
  before; the radial part (the drift off the unit circle) is not in it;
- each accepted (c, s) is put back on the unit circle (`project`) before the accelerations at
  the step's end are evaluated, so the drift never accumulates, even over 10,000 sqrt(l/g).

Written on scalars and tuples that LLVM inlines (kernels/jit.py), so that the lane loop compiles
to one SIMD body. The accelerations at the step's end are evaluated here (stage 1 of the next
step), 10 evaluations per step. Flips are located on Verner's own interpolant of order 7
(`dense_output`: the step's stages again and two more, only on steps where a crossing is
possible).
"""

import math

from numba import njit

from .dynamics import circle_accelerations
from .integrators import scaled_error2
from .jit import INLINE

# The stage matrix: A{i}_{j} is a_ij (1-based; the nodes c_i are its row sums).
_A2_1 = 0.5e-2
_A3_1 = -1.076790123456790123456790123456790123457
_A3_2 = 1.185679012345679012345679012345679012346
_A4_1 = 0.4083333333333333333333333333333333333333e-1
_A4_3 = 0.1225
_A5_1 = 0.6389139236255726780508121615993336109954
_A5_3 = -2.455672638223656809662640566430653894211
_A5_4 = 2.272258714598084131611828404831320283215
_A6_1 = -2.661577375018757131119259297861818119279
_A6_3 = 10.80451388645613769565396655365532838482
_A6_4 = -8.353914657396199411968048547819291691541
_A6_5 = 0.8204875949566569791420417341743839209619
_A7_1 = 6.067741434696770992718360183877276714679
_A7_3 = -24.71127363591108579734203485290746001803
_A7_4 = 20.42751793078889394045773111748346612697
_A7_5 = -1.906157978816647150624096784352757010879
_A7_6 = 1.006172249242068014790040335899474187268
_A8_1 = 12.05467007625320299509109452892778311648
_A8_3 = -49.75478495046898932807257615331444758322
_A8_4 = 41.14288863860467663259698416710157354209
_A8_5 = -4.461760149974004185641911603484815375051
_A8_6 = 2.042334822239174959821717077708608543738
_A8_7 = -0.9834843665406107379530801693870224403537e-1
_A9_1 = 10.13814652288180787641845141981689030769
_A9_3 = -42.64113603171750214622846006736635730625
_A9_4 = 35.76384003992257007135021178023160054034
_A9_5 = -4.348022840392907653340370296908245943710
_A9_6 = 2.009862268377035895441943593011827554771
_A9_7 = 0.3487490460338272405953822853053145879140
_A9_8 = -0.2714390051048312842371587140910297407572
_A10_1 = -45.03007203429867712435322405073769635151
_A10_3 = 187.3272437654588840752418206154201997384
_A10_4 = -154.0288236935018690596728621034510402582
_A10_5 = 18.56465306347536233859492332958439136765
_A10_6 = -7.141809679295078854925420496823551192821
_A10_7 = 1.308808578161378625114762706007696696508
# The 7th-order weights (b2 = b3 = b10 = 0).
_B1 = 0.4715561848627222170431765108838175679569e-1
_B4 = 0.2575056429843415189596436101037687580986
_B5 = 0.2621665397741262047713863095764527711129
_B6 = 0.1521609265673855740323133199165117535523
_B7 = 0.4939969170032484246907175893227876844296
_B8 = -0.2943031171403250441557244744092703429139
_B9 = 0.8131747232495109999734599440136761892478e-1
# The error weights b - bhat (bhat: the embedded 6th-order weights), each the exact difference of
# the published values rounded once.
_E1 = 0.0025470118799310456
_E4 = -0.00965839487279575
_E5 = 0.0420647097563969
_E6 = -0.0666822437469301
_E7 = 0.26500974646212816
_E8 = -0.29430311714032503
_E9 = 0.0813174723249511
_E10 = -0.020295184663356284
# The controller wants err**(-1/7); pow does not vectorize without SVML, so it uses err**(-1/8)
# from four square roots of the squared norm (a slightly more cautious step-size change).
_SAFETY = 0.9
_FAC_MIN = 0.2
_FAC_MAX = 5.0
EVALUATIONS = 10  # right-hand sides per step attempt

# Each stage's row of the matrix, over the stages it weighs (1, 3, 4, ...; row 3 also weighs 2).
_R2 = (_A2_1,)
_R3 = (_A3_1, _A3_2)
_R4 = (_A4_1, _A4_3)
_R5 = (_A5_1, _A5_3, _A5_4)
_R6 = (_A6_1, _A6_3, _A6_4, _A6_5)
_R7 = (_A7_1, _A7_3, _A7_4, _A7_5, _A7_6)
_R8 = (_A8_1, _A8_3, _A8_4, _A8_5, _A8_6, _A8_7)
_R9 = (_A9_1, _A9_3, _A9_4, _A9_5, _A9_6, _A9_7, _A9_8)
_R10 = (_A10_1, _A10_3, _A10_4, _A10_5, _A10_6, _A10_7)
ROWS = (_R2, _R3, _R4, _R5, _R6, _R7, _R8, _R9, _R10)
WEIGHTS = (_B1, _B4, _B5, _B6, _B7, _B8, _B9)  # over stages 1, 4 to 9
ERRORS = (_E1, _E4, _E5, _E6, _E7, _E8, _E9, _E10)  # over stages 1, 4 to 10
# The nodes c_i of stages 2 to 10, the published values (the variational lanes' MEGNO quadrature
# needs each stage's time).
NODES = (
    0.005,
    0.1088888888888888888888888888888888888889,
    0.1633333333333333333333333333333333333333,
    0.4555,
    0.6095094489978381317087004421486024949638,
    0.884,
    0.925,
    1.0,
    1.0,
)


@njit(**INLINE)
def combine(y, h, row, k):
    """y + h sum_j row[j] k[j] for one arm's (c, s, w); k: a tuple of (c', s', w') triples."""
    dc = row[0] * k[0][0]
    ds = row[0] * k[0][1]
    dw = row[0] * k[0][2]
    for j in range(1, len(row)):
        dc += row[j] * k[j][0]
        ds += row[j] * k[j][1]
        dw += row[j] * k[j][2]
    return (y[0] + h * dc, y[1] + h * ds, y[2] + h * dw)


@njit(**INLINE)
def rates(y, g):
    """(c', s', w') of an arm at y = (c, s, w) with angular acceleration g (rad/s^2)."""
    return (-y[1] * y[2], y[0] * y[2], g)


@njit(**INLINE)
def stage(ya, yb, h, row, ka, kb, coeffs):
    """Both arms' derivatives at the stage whose row weighs the derivatives ka, kb."""
    xa = combine(ya, h, row, ka)
    xb = combine(yb, h, row, kb)
    ga, gb = circle_accelerations(xa[0], xa[1], xa[2], xb[0], xb[1], xb[2], coeffs)
    return rates(xa, ga), rates(xb, gb)


@njit(**INLINE)
def vern7_stages(ya, yb, fa, fb, h, coeffs):
    """The derivatives of both arms at stages 1 and 3 to 10 (stage 2 feeds only stage 3), as
    two 9-tuples of triples. Shared by the step and its interpolant (dense_output.vern7_dense),
    so both take the same stages.
    """
    k1a, k1b = rates(ya, fa), rates(yb, fb)
    k2a, k2b = stage(ya, yb, h, _R2, (k1a,), (k1b,), coeffs)
    k3a, k3b = stage(ya, yb, h, _R3, (k1a, k2a), (k1b, k2b), coeffs)
    k4a, k4b = stage(ya, yb, h, _R4, (k1a, k3a), (k1b, k3b), coeffs)
    k5a, k5b = stage(ya, yb, h, _R5, (k1a, k3a, k4a), (k1b, k3b, k4b), coeffs)
    k6a, k6b = stage(ya, yb, h, _R6, (k1a, k3a, k4a, k5a), (k1b, k3b, k4b, k5b), coeffs)
    k7a, k7b = stage(ya, yb, h, _R7, (k1a, k3a, k4a, k5a, k6a), (k1b, k3b, k4b, k5b, k6b),
                     coeffs)  # fmt: skip
    k8a, k8b = stage(ya, yb, h, _R8, (k1a, k3a, k4a, k5a, k6a, k7a),
                     (k1b, k3b, k4b, k5b, k6b, k7b), coeffs)  # fmt: skip
    k9a, k9b = stage(ya, yb, h, _R9, (k1a, k3a, k4a, k5a, k6a, k7a, k8a),
                     (k1b, k3b, k4b, k5b, k6b, k7b, k8b), coeffs)  # fmt: skip
    k10a, k10b = stage(ya, yb, h, _R10, (k1a, k3a, k4a, k5a, k6a, k7a),
                       (k1b, k3b, k4b, k5b, k6b, k7b), coeffs)  # fmt: skip
    return (
        (k1a, k3a, k4a, k5a, k6a, k7a, k8a, k9a, k10a),
        (k1b, k3b, k4b, k5b, k6b, k7b, k8b, k9b, k10b),
    )


@njit(**INLINE)
def _arm_error2(y, n, k, h, rtol, atol):
    # The arm's squared scaled error: the tangential part of (c, s), and the rate.
    e = combine((0.0, 0.0, 0.0), h, ERRORS, (k[0], k[2], k[3], k[4], k[5], k[6], k[7], k[8]))
    tangential = n[0] * e[1] - n[1] * e[0]
    return scaled_error2(tangential, 1.0, 1.0, rtol, atol) + scaled_error2(
        e[2], y[2], n[2], rtol, atol
    )


@njit(**INLINE)
def project(n):
    """(c, s, w) with (c, s) put back on the unit circle."""
    # Back onto the unit circle: 1/sqrt(r2) = 1 - d/2 + 3 d^2/8 + O(d^3) with d = r2 - 1, about
    # the tolerance after a step, so the series is exact to ~1e-19 (and even in s: mirror-safe).
    d = n[0] * n[0] + n[1] * n[1] - 1.0
    f = 1.0 + d * (-0.5 + 0.375 * d)
    return (n[0] * f, n[1] * f, n[2])


@njit(**INLINE)
def vern7_step(ya, yb, fa, fb, h, rtol, atol, coeffs):
    """One Verner 7(6) step of both arms' (c, s, w) with accelerations (fa, fb) at the start.

    Returns the new states (on the unit circle), their accelerations and the squared RMS scaled
    error.
    """
    ka, kb = vern7_stages(ya, yb, fa, fb, h, coeffs)
    na = combine(ya, h, WEIGHTS, (ka[0], ka[2], ka[3], ka[4], ka[5], ka[6], ka[7]))
    nb = combine(yb, h, WEIGHTS, (kb[0], kb[2], kb[3], kb[4], kb[5], kb[6], kb[7]))
    err2 = 0.25 * (_arm_error2(ya, na, ka, h, rtol, atol) + _arm_error2(yb, nb, kb, h, rtol, atol))
    na = project(na)
    nb = project(nb)
    ga, gb = circle_accelerations(na[0], na[1], na[2], nb[0], nb[1], nb[2], coeffs)
    return na, nb, ga, gb, err2


@njit(**INLINE)
def vern7_factor(err2):
    """Factor for the next step size from the squared error norm (NaN -> shrink)."""
    fac = _SAFETY / math.sqrt(math.sqrt(math.sqrt(math.sqrt(err2))))
    fac = _FAC_MAX if fac > _FAC_MAX else fac
    return fac if fac > _FAC_MIN else _FAC_MIN
