"""Verner's "most efficient" 7(6) pair for the double pendulum, one step on scalars, vectorizable.

Verner's pair RKV76.IIa.Efficient (his coefficient file RKV76.IIa.Efficient.00001675585.081206;
10 stages, not FSAL; OrdinaryDiffEq's `Vern7`); the stage matrix and weights are typed in from
the published 40-digit values (as jacobwilliams/rklib's rkv76e lists them; the same strings are
in scripts/rk_tableaus.py, where scripts/rk_lanes.py checks every
order condition in exact arithmetic, and tests/test_verner7.py that these constants are those
values rounded once). The 7th-order solution is propagated; the difference with the embedded
6th-order one is the error estimate.

Written out on scalars like integrators.dp5_step, so that the lane loop compiles to one SIMD body.
The accelerations at the step's end are evaluated here (stage 1 of the next step), 10 evaluations
per step. Flips are located on Verner's own interpolant of order 7 (`dense_output`: the step's
stages again and two more, only on steps where a crossing is possible).
"""

import math

from numba import njit

from .dynamics import accelerations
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


@njit(**INLINE)
def vern7_stages(p1, p2, q1, q2, f1, f2, h, ca, cb, cc, cp, cq):
    """Stages 3 to 10 of a step (stage 2 feeds only stage 3) as four 8-tuples: the rates v and
    accelerations g of each pendulum. Shared by the step and its interpolant
    (dense_output.vern7_dense), so both take the same stages; unused ones are dead code after
    inlining.
    """
    x1 = p1 + h * (_A2_1 * q1)
    x2 = p2 + h * (_A2_1 * q2)
    v1_2 = q1 + h * (_A2_1 * f1)
    v2_2 = q2 + h * (_A2_1 * f2)
    g1_2, g2_2 = accelerations(x1, x2, v1_2, v2_2, ca, cb, cc, cp, cq)
    x1 = p1 + h * (_A3_1 * q1 + _A3_2 * v1_2)
    x2 = p2 + h * (_A3_1 * q2 + _A3_2 * v2_2)
    v1_3 = q1 + h * (_A3_1 * f1 + _A3_2 * g1_2)
    v2_3 = q2 + h * (_A3_1 * f2 + _A3_2 * g2_2)
    g1_3, g2_3 = accelerations(x1, x2, v1_3, v2_3, ca, cb, cc, cp, cq)
    x1 = p1 + h * (_A4_1 * q1 + _A4_3 * v1_3)
    x2 = p2 + h * (_A4_1 * q2 + _A4_3 * v2_3)
    v1_4 = q1 + h * (_A4_1 * f1 + _A4_3 * g1_3)
    v2_4 = q2 + h * (_A4_1 * f2 + _A4_3 * g2_3)
    g1_4, g2_4 = accelerations(x1, x2, v1_4, v2_4, ca, cb, cc, cp, cq)
    x1 = p1 + h * (_A5_1 * q1 + _A5_3 * v1_3 + _A5_4 * v1_4)
    x2 = p2 + h * (_A5_1 * q2 + _A5_3 * v2_3 + _A5_4 * v2_4)
    v1_5 = q1 + h * (_A5_1 * f1 + _A5_3 * g1_3 + _A5_4 * g1_4)
    v2_5 = q2 + h * (_A5_1 * f2 + _A5_3 * g2_3 + _A5_4 * g2_4)
    g1_5, g2_5 = accelerations(x1, x2, v1_5, v2_5, ca, cb, cc, cp, cq)
    x1 = p1 + h * (_A6_1 * q1 + _A6_3 * v1_3 + _A6_4 * v1_4 + _A6_5 * v1_5)
    x2 = p2 + h * (_A6_1 * q2 + _A6_3 * v2_3 + _A6_4 * v2_4 + _A6_5 * v2_5)
    v1_6 = q1 + h * (_A6_1 * f1 + _A6_3 * g1_3 + _A6_4 * g1_4 + _A6_5 * g1_5)
    v2_6 = q2 + h * (_A6_1 * f2 + _A6_3 * g2_3 + _A6_4 * g2_4 + _A6_5 * g2_5)
    g1_6, g2_6 = accelerations(x1, x2, v1_6, v2_6, ca, cb, cc, cp, cq)
    x1 = p1 + h * (_A7_1 * q1 + _A7_3 * v1_3 + _A7_4 * v1_4 + _A7_5 * v1_5 + _A7_6 * v1_6)
    x2 = p2 + h * (_A7_1 * q2 + _A7_3 * v2_3 + _A7_4 * v2_4 + _A7_5 * v2_5 + _A7_6 * v2_6)
    v1_7 = q1 + h * (_A7_1 * f1 + _A7_3 * g1_3 + _A7_4 * g1_4 + _A7_5 * g1_5 + _A7_6 * g1_6)
    v2_7 = q2 + h * (_A7_1 * f2 + _A7_3 * g2_3 + _A7_4 * g2_4 + _A7_5 * g2_5 + _A7_6 * g2_6)
    g1_7, g2_7 = accelerations(x1, x2, v1_7, v2_7, ca, cb, cc, cp, cq)
    x1 = p1 + h * (
        _A8_1 * q1 + _A8_3 * v1_3 + _A8_4 * v1_4 + _A8_5 * v1_5 + _A8_6 * v1_6 + _A8_7 * v1_7
    )
    x2 = p2 + h * (
        _A8_1 * q2 + _A8_3 * v2_3 + _A8_4 * v2_4 + _A8_5 * v2_5 + _A8_6 * v2_6 + _A8_7 * v2_7
    )
    v1_8 = q1 + h * (
        _A8_1 * f1 + _A8_3 * g1_3 + _A8_4 * g1_4 + _A8_5 * g1_5 + _A8_6 * g1_6 + _A8_7 * g1_7
    )
    v2_8 = q2 + h * (
        _A8_1 * f2 + _A8_3 * g2_3 + _A8_4 * g2_4 + _A8_5 * g2_5 + _A8_6 * g2_6 + _A8_7 * g2_7
    )
    g1_8, g2_8 = accelerations(x1, x2, v1_8, v2_8, ca, cb, cc, cp, cq)
    x1 = p1 + h * (
        _A9_1 * q1
        + _A9_3 * v1_3
        + _A9_4 * v1_4
        + _A9_5 * v1_5
        + _A9_6 * v1_6
        + _A9_7 * v1_7
        + _A9_8 * v1_8
    )
    x2 = p2 + h * (
        _A9_1 * q2
        + _A9_3 * v2_3
        + _A9_4 * v2_4
        + _A9_5 * v2_5
        + _A9_6 * v2_6
        + _A9_7 * v2_7
        + _A9_8 * v2_8
    )
    v1_9 = q1 + h * (
        _A9_1 * f1
        + _A9_3 * g1_3
        + _A9_4 * g1_4
        + _A9_5 * g1_5
        + _A9_6 * g1_6
        + _A9_7 * g1_7
        + _A9_8 * g1_8
    )
    v2_9 = q2 + h * (
        _A9_1 * f2
        + _A9_3 * g2_3
        + _A9_4 * g2_4
        + _A9_5 * g2_5
        + _A9_6 * g2_6
        + _A9_7 * g2_7
        + _A9_8 * g2_8
    )
    g1_9, g2_9 = accelerations(x1, x2, v1_9, v2_9, ca, cb, cc, cp, cq)
    x1 = p1 + h * (
        _A10_1 * q1 + _A10_3 * v1_3 + _A10_4 * v1_4 + _A10_5 * v1_5 + _A10_6 * v1_6 + _A10_7 * v1_7
    )
    x2 = p2 + h * (
        _A10_1 * q2 + _A10_3 * v2_3 + _A10_4 * v2_4 + _A10_5 * v2_5 + _A10_6 * v2_6 + _A10_7 * v2_7
    )
    v1_10 = q1 + h * (
        _A10_1 * f1 + _A10_3 * g1_3 + _A10_4 * g1_4 + _A10_5 * g1_5 + _A10_6 * g1_6 + _A10_7 * g1_7
    )
    v2_10 = q2 + h * (
        _A10_1 * f2 + _A10_3 * g2_3 + _A10_4 * g2_4 + _A10_5 * g2_5 + _A10_6 * g2_6 + _A10_7 * g2_7
    )
    g1_10, g2_10 = accelerations(x1, x2, v1_10, v2_10, ca, cb, cc, cp, cq)
    return (
        (v1_3, v1_4, v1_5, v1_6, v1_7, v1_8, v1_9, v1_10),
        (v2_3, v2_4, v2_5, v2_6, v2_7, v2_8, v2_9, v2_10),
        (g1_3, g1_4, g1_5, g1_6, g1_7, g1_8, g1_9, g1_10),
        (g2_3, g2_4, g2_5, g2_6, g2_7, g2_8, g2_9, g2_10),
    )


@njit(**INLINE)
def vern7_step(p1, p2, q1, q2, f1, f2, h, rtol, atol, ca, cb, cc, cp, cq):
    """One Verner 7(6) step from (th1, th2, w1, w2) with accelerations (f1, f2) at the start.

    Returns (th1, th2, w1, w2, f1, f2) at t + h and the squared RMS scaled error.
    """
    v1, v2, g1s, g2s = vern7_stages(p1, p2, q1, q2, f1, f2, h, ca, cb, cc, cp, cq)
    _, v1_4, v1_5, v1_6, v1_7, v1_8, v1_9, v1_10 = v1
    _, v2_4, v2_5, v2_6, v2_7, v2_8, v2_9, v2_10 = v2
    _, g1_4, g1_5, g1_6, g1_7, g1_8, g1_9, g1_10 = g1s
    _, g2_4, g2_5, g2_6, g2_7, g2_8, g2_9, g2_10 = g2s
    n1 = p1 + h * (
        _B1 * q1 + _B4 * v1_4 + _B5 * v1_5 + _B6 * v1_6 + _B7 * v1_7 + _B8 * v1_8 + _B9 * v1_9
    )
    n2 = p2 + h * (
        _B1 * q2 + _B4 * v2_4 + _B5 * v2_5 + _B6 * v2_6 + _B7 * v2_7 + _B8 * v2_8 + _B9 * v2_9
    )
    m1 = q1 + h * (
        _B1 * f1 + _B4 * g1_4 + _B5 * g1_5 + _B6 * g1_6 + _B7 * g1_7 + _B8 * g1_8 + _B9 * g1_9
    )
    m2 = q2 + h * (
        _B1 * f2 + _B4 * g2_4 + _B5 * g2_5 + _B6 * g2_6 + _B7 * g2_7 + _B8 * g2_8 + _B9 * g2_9
    )
    g1, g2 = accelerations(n1, n2, m1, m2, ca, cb, cc, cp, cq)
    e_p1 = h * (
        _E1 * q1
        + _E4 * v1_4
        + _E5 * v1_5
        + _E6 * v1_6
        + _E7 * v1_7
        + _E8 * v1_8
        + _E9 * v1_9
        + _E10 * v1_10
    )
    e_p2 = h * (
        _E1 * q2
        + _E4 * v2_4
        + _E5 * v2_5
        + _E6 * v2_6
        + _E7 * v2_7
        + _E8 * v2_8
        + _E9 * v2_9
        + _E10 * v2_10
    )
    e_q1 = h * (
        _E1 * f1
        + _E4 * g1_4
        + _E5 * g1_5
        + _E6 * g1_6
        + _E7 * g1_7
        + _E8 * g1_8
        + _E9 * g1_9
        + _E10 * g1_10
    )
    e_q2 = h * (
        _E1 * f2
        + _E4 * g2_4
        + _E5 * g2_5
        + _E6 * g2_6
        + _E7 * g2_7
        + _E8 * g2_8
        + _E9 * g2_9
        + _E10 * g2_10
    )
    err2 = 0.25 * (
        scaled_error2(e_p1, p1, n1, rtol, atol)
        + scaled_error2(e_p2, p2, n2, rtol, atol)
        + scaled_error2(e_q1, q1, m1, rtol, atol)
        + scaled_error2(e_q2, q2, m2, rtol, atol)
    )
    return n1, n2, m1, m2, g1, g2, err2


@njit(**INLINE)
def vern7_factor(err2):
    """Factor for the next step size from the squared error norm (NaN -> shrink)."""
    fac = _SAFETY / math.sqrt(math.sqrt(math.sqrt(math.sqrt(err2))))
    fac = _FAC_MAX if fac > _FAC_MAX else fac
    return fac if fac > _FAC_MIN else _FAC_MIN
