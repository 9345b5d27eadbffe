"""Chaos indicators of starts at rest: maximal Lyapunov exponent, MEGNO and the number of flips.

`chaos_indicators` validates, allocates, integrates one of each mirror pair (the tangent of a
mirrored start is the mirrored tangent, and the Jacobian is even, so the indicators of
(theta1, theta2) and (-theta1, -theta2) are equal bit for bit) and hands the rest to
`chaos_core`. Island starts are integrated too: they cannot flip, but they are the regular
orbits whose indicators matter.
"""

import math

import numpy as np
import numpy.typing as npt

from .chaos_core import chaos_core
from .dynamics import SEED_PENDULUM, Pendulum
from .rules import watched
from .starts import as_angles, mirror_unique

# rtol = atol of the variational integration: tests/test_chaos.py and scripts/check_chaos.py
# hold lambda and MEGNO within 1 % of scipy's DOP853 at 1e-12 on well-conditioned starts here.
# Kernel 2.4.0's Verner 7(6) at 3e-10 is as accurate as 2.3.0's DP5(4) at 1e-10 (largest
# relative errors on 300 starts, lambda and <Y>: seed 1.1e-4 and 1.1e-5, were 2.4e-4 and
# 1.3e-4; unequal rods 5.6e-4 and 4.7e-5, were 4.9e-4 and 1.1e-4; docs/explanation/accuracy.md).
CHAOS_TOLERANCE = 3e-10


def default_renormalisation(physics: Pendulum) -> float:
    """The default Benettin interval (s): the time scale sqrt(C/Q) of the pendulum.

    The variational equations are linear in the tangent, so the interval changes nothing but
    rounding; it only keeps |delta| far from overflow (over one interval it grows by about
    exp(lambda tau), a few times).
    """
    return physics.time_scale()


def chaos_indicators(
    theta1: npt.ArrayLike,
    theta2: npt.ArrayLike,
    physics: Pendulum = SEED_PENDULUM,
    *,
    t_max: float = 25.0,
    pendulum: str = "second",
    flip_angle: float = math.pi,
    rtol: float = CHAOS_TOLERANCE,
    atol: float = CHAOS_TOLERANCE,
    renormalise: float | None = None,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.int64]]:
    """(lyapunov in 1/s, MEGNO <Y>, flips) over [0, t_max] s from rest at (theta1, theta2) rad.

    The tangent starts as (1, 1, 0, 0)/sqrt(2) (both starting angles perturbed alike) with
    rates weighed by the time scale tau, |delta|^2 = d1^2 + d2^2 + tau^2 (e1^2 + e2^2); the
    exponent is ln|delta(t_max)| / t_max, MEGNO <Y>(t_max) of Cincotta & Simo (2000) (2 for
    quasi-periodic orbits, about lambda t / 2 for chaotic ones). `flips` counts every pass of
    the watched pendulum(s) (`pendulum` as in `flip_times`; `either`: both added) over the flip
    angle: a crossing of an odd multiple of pi for flip_angle = pi, of a non-zero multiple of
    2 pi for 2 pi. `renormalise`: the Benettin interval (s), default
    `default_renormalisation(physics)`.
    """
    a, b = as_angles(theta1, theta2)
    watch1, watch2 = watched(pendulum)
    renormalise = default_renormalisation(physics) if renormalise is None else renormalise
    for name, value in (("t_max", t_max), ("rtol", rtol), ("renormalise", renormalise)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name}: must be a finite number > 0, got {value!r}")
    if not (math.isfinite(atol) and atol >= 0):
        raise ValueError(f"atol: must be a finite number >= 0, got {atol!r}")
    if flip_angle not in (math.pi, 2 * math.pi):
        raise ValueError(f"flip_angle: must be pi or 2 pi, got {flip_angle!r}")

    ua, ub, back = mirror_unique(a, b)
    lyapunov = np.empty(ua.shape[0])
    megno = np.empty(ua.shape[0])
    flips = np.empty(ua.shape[0])
    tau = physics.time_scale()
    if ua.shape[0]:
        chaos_core(
            ua, ub, lyapunov, megno, flips, physics.coefficients(), float(t_max), watch1,
            watch2, flip_angle == 2 * math.pi, float(rtol), float(atol), 1e-2 * tau, 0.25 * tau,
            tau, float(renormalise),
        )  # fmt: skip
    return lyapunov[back], megno[back], flips[back].astype(np.int64)
