"""Public flip-time functions: validate, allocate, skip what needs no integration, call the core."""

import math

import numpy as np
import numpy.typing as npt

from .dynamics import coefficients, energy_of
from .lanes import flip_times_core

PENDULUMS = ("second", "first", "either")

# Default rtol = atol per watched pendulum: the loosest round values that meet the accuracy bar
# (README, "Accuracy"; measured by scripts/check_accuracy.py against scipy's DOP853). The first
# pendulum's flip is far more sensitive to integration error than the second's: at 5e-10 the
# second agreed on 1974/1974 well-conditioned seed points, the first on only 683/687.
DEFAULT_TOLERANCE = {"second": 5e-10, "first": 2e-11, "either": 2e-11}
# For whole trajectories (simulate): energy drifts well under 1e-6 m g l over 25 s at this.
TRAJECTORY_TOLERANCE = 5e-10


def default_tolerance(pendulum: str) -> float:
    """The default rtol (= atol) of `flip_times` for a flip rule."""
    _watched(pendulum)
    return DEFAULT_TOLERANCE[pendulum]


def as_angles(
    theta1: npt.ArrayLike, theta2: npt.ArrayLike
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Two equal-length 1-D float64 arrays of finite angles (rad), or ValueError."""
    a = np.ascontiguousarray(theta1, dtype=np.float64)
    b = np.ascontiguousarray(theta2, dtype=np.float64)
    for name, arr in (("theta1", a), ("theta2", b)):
        if arr.ndim != 1:
            raise ValueError(f"{name}: expected a 1-D array, got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name}: angles must be finite (found NaN or inf)")
    if a.shape != b.shape:
        raise ValueError(f"theta1, theta2: lengths differ ({a.shape[0]} != {b.shape[0]})")
    return a, b


def _watched(pendulum: str) -> tuple[bool, bool]:
    if pendulum not in PENDULUMS:
        raise ValueError(f"pendulum: expected one of {PENDULUMS}, got {pendulum!r}")
    return pendulum in ("first", "either"), pendulum in ("second", "either")


def island_margin(
    theta1: npt.ArrayLike,
    theta2: npt.ArrayLike,
    model: str = "point",
    g: float = 9.81,
    length: float = 1.0,
    mass: float = 1.0,
    pendulum: str = "second",
    length2: float | None = None,
    mass2: float | None = None,
) -> npt.NDArray[np.float64]:
    """How far (J) inside the energy island a start at rest lies: > 0 where it can never flip.

    Angles in rad, any broadcastable shapes. With V = -P cos th1 - Q cos th2 the second
    pendulum at the top needs V >= Q - P, the first P - Q (PHYSICS.md, "The energy island"), so
    the second can never flip where P cos th1 + Q cos th2 > P - Q, the first where it exceeds
    Q - P, and `either` needs both.
    """
    _watched(pendulum)
    _, _, _, cp, cq = coefficients(model, g, length, mass, length2, mass2)
    threshold = {"second": cp - cq, "first": cq - cp, "either": abs(cp - cq)}[pendulum]
    return cp * np.cos(theta1) + cq * np.cos(theta2) - threshold


def never_flips(
    theta1: npt.ArrayLike,
    theta2: npt.ArrayLike,
    model: str = "point",
    g: float = 9.81,
    length: float = 1.0,
    mass: float = 1.0,
    pendulum: str = "second",
    length2: float | None = None,
    mass2: float | None = None,
) -> npt.NDArray[np.bool_]:
    """The exact energy island: True where the watched pendulum(s) can never flip (from rest)."""
    a, b = as_angles(theta1, theta2)
    return island_margin(a, b, model, g, length, mass, pendulum, length2, mass2) > 0


def energy(
    theta1: npt.ArrayLike,
    theta2: npt.ArrayLike,
    omega1: npt.ArrayLike = 0.0,
    omega2: npt.ArrayLike = 0.0,
    model: str = "point",
    g: float = 9.81,
    length: float = 1.0,
    mass: float = 1.0,
    length2: float | None = None,
    mass2: float | None = None,
) -> npt.NDArray[np.float64]:
    """Total energy H = T + V in J (SI inputs: rad, rad/s, m, kg, m/s^2)."""
    coeffs = coefficients(model, g, length, mass, length2, mass2)
    return energy_of(theta1, theta2, omega1, omega2, coeffs)


def time_scale(coeffs: tuple[float, ...]) -> float:
    """sqrt(C / Q) in s: the second arm's own period scale (sqrt(l/g) for point masses)."""
    return math.sqrt(coeffs[2] / coeffs[4])


def mirror_unique(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Representatives of the points up to (a, b) -> (-a, -b), and the map back to all points.

    The flip time is mirror-symmetric bit for bit, so each pair is integrated once.
    """
    flip = (a < 0) | ((a == 0) & (b < 0))
    key = np.where(flip, -a, a) + 1j * np.where(flip, -b, b)
    uniq, inverse = np.unique(key, return_inverse=True)
    return np.ascontiguousarray(uniq.real), np.ascontiguousarray(uniq.imag), inverse


def flip_times(
    theta1: npt.ArrayLike,
    theta2: npt.ArrayLike,
    model: str = "point",
    g: float = 9.81,
    length: float = 1.0,
    mass: float = 1.0,
    t_max: float = 25.0,
    pendulum: str = "second",
    flip_angle: float = math.pi,
    length2: float | None = None,
    mass2: float | None = None,
    rtol: float | None = None,
    atol: float | None = None,
) -> npt.NDArray[np.float64]:
    """Time (s) of the first flip from rest at each (theta1, theta2) in rad; inf if none by t_max.

    A flip is |theta_k| reaching `flip_angle` (pi: over the top; 2 pi: a full turn) for the
    watched pendulum(s) k. Starts already at or past the angle flip at t = 0. rtol and atol
    default to `default_tolerance(pendulum)`.
    """
    a, b = as_angles(theta1, theta2)
    watch1, watch2 = _watched(pendulum)
    rtol = default_tolerance(pendulum) if rtol is None else rtol
    atol = default_tolerance(pendulum) if atol is None else atol
    coeffs = coefficients(model, g, length, mass, length2, mass2)
    for name, value in (("t_max", t_max), ("flip_angle", flip_angle), ("rtol", rtol)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name}: must be a finite number > 0, got {value!r}")
    if not (math.isfinite(atol) and atol >= 0):
        raise ValueError(f"atol: must be a finite number >= 0, got {atol!r}")

    out = np.full(a.shape, np.inf)
    over = ((np.abs(a) >= flip_angle) & watch1) | ((np.abs(b) >= flip_angle) & watch2)
    out[over] = 0.0
    todo = ~over & ~never_flips(a, b, model, g, length, mass, pendulum, length2, mass2)
    if not todo.any():
        return out
    ua, ub, back = mirror_unique(a[todo], b[todo])
    result = np.empty(ua.shape[0])
    tau = time_scale(coeffs)
    flip_times_core(
        ua, ub, result, coeffs, float(t_max), watch1, watch2, float(flip_angle),
        float(rtol), float(atol), 1e-2 * tau, 0.25 * tau,
    )  # fmt: skip
    out[todo] = result[back]
    return out
