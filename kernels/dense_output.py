"""Verner's 7th-order interpolant of his 7(6) pair: where in a step each arm's (cos, sin) is.

Six more stages (11 is the step's end, whose derivatives the step already has; 12 to 16 below)
and weights b_i(s) = sum_k r_ik s^k (k = 1..7) of stages 1, 4-9 and 11-16, typed in from the
published 40-digit values (scripts/rk_tableaus.py's VERN7_DENSE), here as the doubles they round
to (tests/test_verner7.py checks each is its published value rounded once, and
scripts/rk_lanes.py's check_dense the order conditions). Stages 14 to 16 need no accelerations
(c' = -s w and s' = c w depend on the state alone): two evaluations more than the step.
Straight-line code on scalars, like the step, so that flip_core._locate runs it as one SIMD loop
over a batch of steps.
"""

from numba import njit

from .jit import INLINE
from .verner7 import combine, rates, stage, vern7_stages

# _X{i}_{j}: the extra stages' matrix.
_X12_1 = 0.0523222769159969
_X12_4 = 0.22495861826705715
_X12_5 = 0.017443709248776376
_X12_6 = -0.007669379876829393
_X12_7 = 0.03435896044073285
_X12_8 = -0.0410209723009395
_X12_9 = 0.025651133005205617
_X12_11 = -0.0160443457
_X13_1 = 0.053053341257859085
_X13_4 = 0.12195301011401886
_X13_5 = 0.017746840737602496
_X13_6 = -0.0005928372667681495
_X13_7 = 0.008381833970853752
_X13_8 = -0.01293369259698612
_X13_9 = 0.009412056815253861
_X13_11 = -0.005353253107275676
_X13_12 = -0.06666729992455811
_X14_1 = 0.03887903257436304
_X14_4 = -0.0024403203308301317
_X14_5 = -0.0013928917214672623
_X14_6 = -0.00047446291558680135
_X14_7 = 0.00039207932413159514
_X14_8 = -0.00040554733285128004
_X14_9 = 0.00019897093147716726
_X14_11 = -0.00010278198793179169
_X14_12 = 0.03385661513870267
_X14_13 = 0.1814893063199928
_X15_1 = 0.05723681204690013
_X15_4 = 0.22265948066761182
_X15_5 = 0.12344864200186899
_X15_6 = 0.04006332526666491
_X15_7 = -0.05269894848581452
_X15_8 = 0.04765971214244523
_X15_9 = -0.02138895885042213
_X15_11 = 0.015193891064036402
_X15_12 = 0.12060546716289655
_X15_13 = -0.022779423016187374
_X16_1 = 0.051372038802756814
_X16_4 = 0.5414214473439406
_X16_5 = 0.350399806692184
_X16_6 = 0.14193112269692182
_X16_7 = 0.10527377478429423
_X16_8 = -0.031081847805874016
_X16_9 = -0.007401883149519145
_X16_11 = -0.006377932504865363
_X16_12 = -0.17325495908361865
_X16_13 = -0.18228156777622026
# _W{i}: the coefficients of s^1 .. s^7 in the weight b_i(s) of stage i.
_W1 = (1.0, -8.413387198332767, 33.675508884490895, -70.80159089484886,
       80.64695108301298, -47.19413969837522, 11.133813442539243)  # fmt: skip
_W4 = (0.0, 8.754921980674396, -88.4596828699771, 346.9017638429916,
       -629.2580030059837, 529.6773755604193, -167.35886986514018)  # fmt: skip
_W5 = (0.0, 8.913387586637922, -90.06081846893218, 353.1807459217058,
       -640.6476819744374, 539.2646279047156, -170.38809442991547)  # fmt: skip
_W6 = (0.0, 5.1733120298478, -52.271115900055385, 204.9853867374073,
       -371.8306118563603, 312.9880934374529, -98.89290352172495)  # fmt: skip
_W7 = (0.0, 16.79537744079696, -169.70040000059728, 665.4937727009246,
       -1207.1638892336007, 1016.1291515818546, -321.06001557237494)  # fmt: skip
_W8 = (0.0, -10.005997536098665, 101.1005433052275, -396.47391512378437,
       719.1787707014183, -605.3681033918824, 191.27439892797935)  # fmt: skip
_W9 = (0.0, 2.764708833638599, -27.934602637390462, 109.54779186137893,
       -198.7128113064482, 167.26633571640318, -52.85010499525706)  # fmt: skip
_W11 = (0.0, -2.1696320280163506, 22.016696037569876, -86.90152427798948,
        159.22388973861476, -135.9618306534588, 43.792401183280006)  # fmt: skip
_W12 = (0.0, -4.890070188793804, 22.75407737425176, -30.78034218537731,
        -2.797194317207249, 31.369456637508403, -15.655927320381801)  # fmt: skip
_W13 = (0.0, 10.862170929551967, -50.542971417827104, 68.37148040407511,
        6.213326521632409, -69.68006323194157, 34.776056794509195)  # fmt: skip
_W14 = (0.0, -11.37286691922923, 130.79058078246717, -488.65113677785604,
        832.2148793276441, -664.7743368554426, 201.79288044241662)  # fmt: skip
_W15 = (0.0, -5.919778732715007, 63.27679965889219, -265.432682088738,
        520.1009254140611, -467.412109533902, 155.3868452824017)  # fmt: skip
_W16 = (0.0, -10.492146197961823, 105.35538525188011, -409.43975011988937,
        732.831448907654, -606.3044574733512, 188.0495196316683)  # fmt: skip
# The rows of the extra stages over stages 1, 4-9, 11 (and 12, 13), and the weights of all 13.
_ROW12 = (_X12_1, _X12_4, _X12_5, _X12_6, _X12_7, _X12_8, _X12_9, _X12_11)
_ROW13 = (_X13_1, _X13_4, _X13_5, _X13_6, _X13_7, _X13_8, _X13_9, _X13_11, _X13_12)
_ROW14 = (_X14_1, _X14_4, _X14_5, _X14_6, _X14_7, _X14_8, _X14_9, _X14_11, _X14_12, _X14_13)
_ROW15 = (_X15_1, _X15_4, _X15_5, _X15_6, _X15_7, _X15_8, _X15_9, _X15_11, _X15_12, _X15_13)
_ROW16 = (_X16_1, _X16_4, _X16_5, _X16_6, _X16_7, _X16_8, _X16_9, _X16_11, _X16_12, _X16_13)
_WEIGHTS = (_W1, _W4, _W5, _W6, _W7, _W8, _W9, _W11, _W12, _W13, _W14, _W15, _W16)


@njit(**INLINE)
def vern7_dense(ya, yb, fa, fb, h, na, nb, ga, gb, coeffs):
    """Verner's interpolant of both arms' cos and sin over an accepted step, as polynomials in
    s = (t - t0) / h: four 8-tuples (c1, s1, c2, s2), the coefficients of s^0 .. s^7.

    The step went from (ya, yb) with accelerations (fa, fb) to (na, nb) with (ga, gb) in h
    seconds. Order 7, like the step (tests/test_verner7.py). Recomputes the step's stages and
    two more: 10 evaluations, spent only on steps where a crossing is possible, in a SIMD loop
    over a batch of such steps (flip_core._locate).
    """
    ka, kb = vern7_stages(ya, yb, fa, fb, h, coeffs)
    ua = (ka[0], ka[2], ka[3], ka[4], ka[5], ka[6], ka[7], rates(na, ga))
    ub = (kb[0], kb[2], kb[3], kb[4], kb[5], kb[6], kb[7], rates(nb, gb))
    k12a, k12b = stage(ya, yb, h, _ROW12, ua, ub, coeffs)
    va = ua + (k12a,)
    vb = ub + (k12b,)
    k13a, k13b = stage(ya, yb, h, _ROW13, va, vb, coeffs)
    xa = va + (k13a,)
    xb = vb + (k13b,)
    # The angles' derivatives at stages 14 to 16 need no acceleration (their w' is unused).
    wa = xa + (rates(combine(ya, h, _ROW14, xa), 0.0), rates(combine(ya, h, _ROW15, xa), 0.0),
               rates(combine(ya, h, _ROW16, xa), 0.0))  # fmt: skip
    wb = xb + (rates(combine(yb, h, _ROW14, xb), 0.0), rates(combine(yb, h, _ROW15, xb), 0.0),
               rates(combine(yb, h, _ROW16, xb), 0.0))  # fmt: skip
    return (
        _polynomial(ya[0], h, wa, 0), _polynomial(ya[1], h, wa, 1),
        _polynomial(yb[0], h, wb, 0), _polynomial(yb[1], h, wb, 1),
    )  # fmt: skip


@njit(**INLINE)
def _polynomial(y0, h, k, part):
    # The coefficients of s^0 .. s^7 of component `part` (0: cos, 1: sin), y0 + h sum_i b_i(s)
    # (its derivative at stage i), from the derivatives k at the interpolant's 13 stages.
    c = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    for i in range(len(k)):
        c = _axpy(c, k[i][part], _WEIGHTS[i])
    return (y0, h * c[0], h * c[1], h * c[2], h * c[3], h * c[4], h * c[5], h * c[6])


@njit(**INLINE)
def _axpy(c, r, w):
    # c + r w for 7-tuples: one stage's share of the seven coefficients.
    return (
        c[0] + r * w[0], c[1] + r * w[1], c[2] + r * w[2], c[3] + r * w[3], c[4] + r * w[4],
        c[5] + r * w[5], c[6] + r * w[6],
    )  # fmt: skip


@njit(**INLINE)
def dense_value(c, s):
    """The interpolant with coefficients c (vern7_dense) at s in [0, 1], by Horner's rule."""
    inner = c[4] + s * (c[5] + s * (c[6] + s * c[7]))
    return c[0] + s * (c[1] + s * (c[2] + s * (c[3] + s * inner)))
