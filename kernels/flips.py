"""The flip rule, the energy island, default tolerances, and the public `flip_times`.

`flip_times` validates, allocates, skips what needs no integration (starts already over the
angle, the island, one of each mirror pair) and hands the rest to `flip_core`.
"""

import math

import numpy as np
import numpy.typing as npt

from .dynamics import SEED_PENDULUM, Pendulum
from .flip_core import flip_times_core
from .starts import as_angles, mirror_unique

PENDULUMS = ("second", "first", "either")

# Default rtol = atol per watched pendulum: the loosest round values that meet the accuracy bar
# (README, "Accuracy"; measured by scripts/check_accuracy.py against scipy's DOP853). The first
# pendulum's flip is far more sensitive to integration error than the second's: at 5e-10 the
# second agreed on 1974/1974 well-conditioned seed points, the first on only 683/687.
DEFAULT_TOLERANCE = {"second": 5e-10, "first": 2e-11, "either": 2e-11}


def default_tolerance(pendulum: str) -> float:
    """The default rtol (= atol) of `flip_times` for a flip rule."""
    watched(pendulum)
    return DEFAULT_TOLERANCE[pendulum]


def watched(pendulum: str) -> tuple[bool, bool]:
    """(first watched, second watched) for a flip rule, or ValueError."""
    if pendulum not in PENDULUMS:
        raise ValueError(f"pendulum: expected one of {PENDULUMS}, got {pendulum!r}")
    return pendulum in ("first", "either"), pendulum in ("second", "either")


def island_margin(
    theta1: npt.ArrayLike,
    theta2: npt.ArrayLike,
    physics: Pendulum = SEED_PENDULUM,
    *,
    pendulum: str = "second",
) -> npt.NDArray[np.float64]:
    """How far (J) inside the energy island a start at rest lies: > 0 where it can never flip.

    Angles in rad, any broadcastable shapes. With V = -P cos th1 - Q cos th2 the second
    pendulum at the top needs V >= Q - P, the first P - Q (PHYSICS.md, "The energy island"), so
    the second can never flip where P cos th1 + Q cos th2 > P - Q, the first where it exceeds
    Q - P, and `either` needs both.
    """
    watched(pendulum)
    _, _, _, cp, cq = physics.coefficients()
    threshold = {"second": cp - cq, "first": cq - cp, "either": abs(cp - cq)}[pendulum]
    return cp * np.cos(theta1) + cq * np.cos(theta2) - threshold


def never_flips(
    theta1: npt.ArrayLike,
    theta2: npt.ArrayLike,
    physics: Pendulum = SEED_PENDULUM,
    *,
    pendulum: str = "second",
) -> npt.NDArray[np.bool_]:
    """The exact energy island: True where the watched pendulum(s) can never flip (from rest)."""
    a, b = as_angles(theta1, theta2)
    return island_margin(a, b, physics, pendulum=pendulum) > 0


def flip_times(
    theta1: npt.ArrayLike,
    theta2: npt.ArrayLike,
    physics: Pendulum = SEED_PENDULUM,
    *,
    t_max: float = 25.0,
    pendulum: str = "second",
    flip_angle: float = math.pi,
    rtol: float | None = None,
    atol: float | None = None,
) -> npt.NDArray[np.float64]:
    """Time (s) of the first flip from rest at each (theta1, theta2) in rad; inf if none by t_max.

    A flip is |theta_k| reaching `flip_angle` (pi: over the top; 2 pi: a full turn) for the
    watched pendulum(s) k. Starts already at or past the angle flip at t = 0. rtol and atol
    default to `default_tolerance(pendulum)`.
    """
    a, b = as_angles(theta1, theta2)
    watch1, watch2 = watched(pendulum)
    rtol = default_tolerance(pendulum) if rtol is None else rtol
    atol = default_tolerance(pendulum) if atol is None else atol
    for name, value in (("t_max", t_max), ("flip_angle", flip_angle), ("rtol", rtol)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name}: must be a finite number > 0, got {value!r}")
    if not (math.isfinite(atol) and atol >= 0):
        raise ValueError(f"atol: must be a finite number >= 0, got {atol!r}")

    out = np.full(a.shape, np.inf)
    over = ((np.abs(a) >= flip_angle) & watch1) | ((np.abs(b) >= flip_angle) & watch2)
    out[over] = 0.0
    todo = ~over & ~never_flips(a, b, physics, pendulum=pendulum)
    if not todo.any():
        return out
    ua, ub, back = mirror_unique(a[todo], b[todo])
    result = np.empty(ua.shape[0])
    tau = physics.time_scale()
    flip_times_core(
        ua, ub, result, physics.coefficients(), float(t_max), watch1, watch2, float(flip_angle),
        float(rtol), float(atol), 1e-2 * tau, 0.25 * tau,
    )  # fmt: skip
    out[todo] = result[back]
    return out
