"""The double pendulum's equations of motion, in the coefficients of PHYSICS.md.

    A th1'' + B cos(d) th2'' = -B sin(d) w2^2 - P sin th1
    B cos(d) th1'' + C th2'' =  B sin(d) w1^2 - Q sin th2,      d = th1 - th2

`point` and `rod` models, equal or unequal arms, reduce to the five numbers (A, B, C, P, Q).
"""

import math

import numpy as np
from numba import njit

from .trig import FASTMATH, sincos

MODELS = ("point", "rod")


def coefficients(
    model: str = "point",
    g: float = 9.81,
    length: float = 1.0,
    mass: float = 1.0,
    length2: float | None = None,
    mass2: float | None = None,
) -> tuple[float, float, float, float, float]:
    """(A, B, C, P, Q) for a model; lengths in m, masses in kg, g in m/s^2."""
    if model not in MODELS:
        raise ValueError(f"model: expected one of {MODELS}, got {model!r}")
    l1, m1 = float(length), float(mass)
    l2 = l1 if length2 is None else float(length2)
    m2 = m1 if mass2 is None else float(mass2)
    for name, value in (("g", g), ("length", l1), ("mass", m1), ("length2", l2), ("mass2", m2)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name}: must be a finite number > 0, got {value!r}")
    if model == "point":
        a1, a2, i1, i2 = l1, l2, 0.0, 0.0
    else:
        a1, a2, i1, i2 = l1 / 2, l2 / 2, m1 * l1**2 / 12, m2 * l2**2 / 12
    big_a = i1 + m1 * a1**2 + m2 * l1**2
    big_b = m2 * l1 * a2
    big_c = i2 + m2 * a2**2
    big_p = g * (m1 * a1 + m2 * l1)
    big_q = g * m2 * a2
    return big_a, big_b, big_c, big_p, big_q


@njit(inline="always", fastmath=FASTMATH, error_model="numpy", cache=True)
def accelerations(th1, th2, w1, w2, big_a, big_b, big_c, big_p, big_q):
    """(th1'', th2'') in rad/s^2, two vectorizable sin/cos pairs per call."""
    s1, c1 = sincos(th1)
    s2, c2 = sincos(th2)
    sd = s1 * c2 - c1 * s2  # sin(th1 - th2)
    cd = c1 * c2 + s1 * s2  # cos(th1 - th2)
    bc = big_b * cd
    rhs1 = -big_b * sd * w2 * w2 - big_p * s1
    rhs2 = big_b * sd * w1 * w1 - big_q * s2
    inv_det = 1.0 / (big_a * big_c - bc * bc)
    return (big_c * rhs1 - bc * rhs2) * inv_det, (big_a * rhs2 - bc * rhs1) * inv_det


def energy_of(th1, th2, w1, w2, coeffs):
    """H = T + V in J for arrays of states (numpy, not jitted: not a hot path)."""
    big_a, big_b, big_c, big_p, big_q = coeffs
    th1, th2, w1, w2 = (np.asarray(v, dtype=np.float64) for v in (th1, th2, w1, w2))
    kinetic = 0.5 * big_a * w1**2 + 0.5 * big_c * w2**2 + big_b * w1 * w2 * np.cos(th1 - th2)
    return kinetic - big_p * np.cos(th1) - big_q * np.cos(th2)
