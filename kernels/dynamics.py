"""The double pendulum and its equations of motion, in the coefficients of PHYSICS.md.

    A th1'' + B cos(d) th2'' = -B sin(d) w2^2 - P sin th1
    B cos(d) th1'' + C th2'' =  B sin(d) w1^2 - Q sin th2,      d = th1 - th2

`point` and `rod` models, equal or unequal arms, reduce to the five numbers (A, B, C, P, Q).
"""

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from numba import njit

from .jit import INLINE
from .trig import sincos

MODELS = ("point", "rod")


@dataclass(frozen=True)
class Pendulum:
    """One double pendulum: `point` masses on light rods or uniform `rod`s; SI units.

    g in m/s^2, lengths in m, masses in kg; `length2` and `mass2` default to the first arm's.
    Every kernel takes the physics as one of these, so the list of physical parameters is
    written here and nowhere else. Invalid values raise ValueError naming the field.
    """

    model: str = "point"
    g: float = 9.81
    length: float = 1.0
    mass: float = 1.0
    length2: float | None = None
    mass2: float | None = None

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ValueError(f"model: expected one of {MODELS}, got {self.model!r}")
        for name in ("g", "length", "mass", "length2", "mass2"):
            value = getattr(self, name)
            if value is None and name in ("length2", "mass2"):
                continue
            if isinstance(value, bool) or not isinstance(value, int | float | np.number):
                raise ValueError(f"{name}: must be a number, got {value!r}")
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: must be a finite number > 0, got {value!r}")

    @property
    def arm2(self) -> tuple[float, float]:
        """(length, mass) of the second arm, in m and kg."""
        length2 = self.length if self.length2 is None else self.length2
        mass2 = self.mass if self.mass2 is None else self.mass2
        return float(length2), float(mass2)

    def coefficients(self) -> tuple[float, float, float, float, float]:
        """(A, B, C, P, Q): kg m^2 for A, B, C and J for P, Q."""
        l1, m1 = float(self.length), float(self.mass)
        l2, m2 = self.arm2
        if self.model == "point":
            a1, a2, i1, i2 = l1, l2, 0.0, 0.0
        else:
            a1, a2, i1, i2 = l1 / 2, l2 / 2, m1 * l1**2 / 12, m2 * l2**2 / 12
        big_a = i1 + m1 * a1**2 + m2 * l1**2
        big_b = m2 * l1 * a2
        big_c = i2 + m2 * a2**2
        big_p = self.g * (m1 * a1 + m2 * l1)
        big_q = self.g * m2 * a2
        return big_a, big_b, big_c, big_p, big_q

    def time_scale(self) -> float:
        """sqrt(C / Q) in s: the second arm's own period scale (sqrt(l/g) for point masses).

        The kernels' first trial step and largest step are fractions of it.
        """
        _, _, big_c, _, big_q = self.coefficients()
        return math.sqrt(big_c / big_q)

    def time_unit(self) -> float:
        """sqrt(l/g) in s with l the first arm's length: the unit of Heyl's bands."""
        return math.sqrt(self.length / self.g)


# The seed project's pendulum (point masses, 1 m, 1 kg, g = 9.81 m/s^2): every kernel's default.
SEED_PENDULUM = Pendulum()


@njit(**INLINE)
def circle_terms(s1, c1, s2, c2, w1, w2, big_a, big_b, big_c, big_p, big_q):
    """The equations of motion at one state given by the sines and cosines of its angles.

    Returns (s1, c1, s2, c2, sd, cd, bc, rhs1, rhs2, inv_det, acc1, acc2): the four given
    values, sin/cos of the difference d (products only), B cos d, both right-hand sides,
    1 / det and the two accelerations (rad/s^2). The one body of the equations of motion: the
    flip lanes, which carry (cos, sin) of each angle, call it through `circle_accelerations`,
    the angle form (`equation_terms`) after one sincos per angle, and the tangent
    (variational.tangent_accelerations) differentiates its pieces.
    """
    sd = s1 * c2 - c1 * s2  # sin(th1 - th2)
    cd = c1 * c2 + s1 * s2  # cos(th1 - th2)
    bc = big_b * cd
    rhs1 = -big_b * sd * w2 * w2 - big_p * s1
    rhs2 = big_b * sd * w1 * w1 - big_q * s2
    inv_det = 1.0 / (big_a * big_c - bc * bc)
    acc1 = (big_c * rhs1 - bc * rhs2) * inv_det
    acc2 = (big_a * rhs2 - bc * rhs1) * inv_det
    return s1, c1, s2, c2, sd, cd, bc, rhs1, rhs2, inv_det, acc1, acc2


@njit(**INLINE)
def equation_terms(th1, th2, w1, w2, big_a, big_b, big_c, big_p, big_q):
    """`circle_terms` at angles th1, th2 (rad): two vectorizable sin/cos pairs first."""
    s1, c1 = sincos(th1)
    s2, c2 = sincos(th2)
    return circle_terms(s1, c1, s2, c2, w1, w2, big_a, big_b, big_c, big_p, big_q)


@njit(**INLINE)
def accelerations(th1, th2, w1, w2, big_a, big_b, big_c, big_p, big_q):
    """(th1'', th2'') in rad/s^2, two vectorizable sin/cos pairs per call."""
    terms = equation_terms(th1, th2, w1, w2, big_a, big_b, big_c, big_p, big_q)
    return terms[10], terms[11]


@njit(**INLINE)
def circle_accelerations(c1, s1, w1, c2, s2, w2, coeffs):
    """(th1'', th2'') in rad/s^2 from each arm's (cos, sin, omega): products only, no trig."""
    ca, cb, cc, cp, cq = coeffs
    terms = circle_terms(s1, c1, s2, c2, w1, w2, ca, cb, cc, cp, cq)
    return terms[10], terms[11]


def energy(
    theta1: npt.ArrayLike,
    theta2: npt.ArrayLike,
    omega1: npt.ArrayLike = 0.0,
    omega2: npt.ArrayLike = 0.0,
    physics: Pendulum = SEED_PENDULUM,
) -> npt.NDArray[np.float64]:
    """Total energy H = T + V in J of states (rad, rad/s); numpy, not jitted: not a hot path."""
    big_a, big_b, big_c, big_p, big_q = physics.coefficients()
    th1, th2, w1, w2 = theta1, theta2, omega1, omega2
    th1, th2, w1, w2 = (np.asarray(v, dtype=np.float64) for v in (th1, th2, w1, w2))
    kinetic = 0.5 * big_a * w1**2 + 0.5 * big_c * w2**2 + big_b * w1 * w2 * np.cos(th1 - th2)
    return kinetic - big_p * np.cos(th1) - big_q * np.cos(th2)
