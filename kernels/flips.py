"""The energy island and the public `flip_times` (the flip rules and their tolerances:
kernels/rules.py).

`flip_times` validates, allocates, skips what needs no integration (starts already over the
angle, the island, one of each mirror pair) and hands the rest to `flip_core`; with
`with_states` it also hands back where each integration stopped, and `continue_flips` goes on
from there to a later t_max, exactly as one longer run would.
"""

import math

import numpy as np
import numpy.typing as npt

from .dynamics import SEED_PENDULUM, Pendulum
from .flip_core import flip_times_core
from .rules import default_tolerance, watched
from .starts import as_angles, mirror_unique
from .state import MIRROR_SIGN, STATE_FIELDS

# A saved state under the mirror (th1, th2) -> (-th1, -th2) (kernels/state.py).
_MIRROR_SIGN = np.array(MIRROR_SIGN, dtype=np.float64)
# The flip angles the lanes know (rad): they test a flip on cos and sin (kernels/crossings.py).
FLIP_ANGLES = (math.pi, 2 * math.pi)
_NO_START = np.empty((0, len(STATE_FIELDS)))
_NO_STEPS = np.empty((0, 2), dtype=np.int64)  # no step counting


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
    with_states: bool = False,
) -> npt.NDArray[np.float64] | tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Time (s) of the first flip from rest at each (theta1, theta2) in rad; inf if none by t_max.

    A flip is |theta_k| reaching `flip_angle` (pi: over the top; 2 pi: a full turn) for the
    watched pendulum(s) k. Starts already at or past the angle flip at t = 0. rtol and atol
    default to `default_tolerance(pendulum)`. With `with_states`, also an (n, 12) array: each
    integrated start's state (`STATE_FIELDS`, kernels/state.py: time, step, cos and sin of both
    angles, rates, accelerations, passages over the top) at the start of its last accepted
    step; NaN rows for starts that needed no integration.
    """
    a, b = as_angles(theta1, theta2)
    settings = _settings(t_max, pendulum, flip_angle, rtol, atol)
    out = np.full(a.shape, np.inf)
    states = np.full((a.shape[0], len(STATE_FIELDS)), np.nan)
    watch1, watch2 = watched(pendulum)
    over = ((np.abs(a) >= flip_angle) & watch1) | ((np.abs(b) >= flip_angle) & watch2)
    out[over] = 0.0
    todo = ~over & ~never_flips(a, b, physics, pendulum=pendulum)
    if todo.any():
        out[todo], states[todo] = _integrate(a[todo], b[todo], None, physics, settings)
    return (out, states) if with_states else out


def continue_flips(
    theta1: npt.ArrayLike,
    theta2: npt.ArrayLike,
    states: npt.ArrayLike,
    physics: Pendulum = SEED_PENDULUM,
    *,
    t_max: float,
    pendulum: str = "second",
    flip_angle: float = math.pi,
    rtol: float | None = None,
    atol: float | None = None,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Go on from `flip_times(..., with_states=True)` states to a later t_max (s).

    Each start (rad) goes on from its saved state with the same settings it was integrated
    with; the flip times and states are those of one run from rest to t_max, bit for bit. A
    state whose time is at or past t_max gives inf and itself back.
    """
    a, b = as_angles(theta1, theta2)
    start = np.ascontiguousarray(states, dtype=np.float64)
    if start.shape != (a.shape[0], len(STATE_FIELDS)) or not np.all(np.isfinite(start)):
        raise ValueError(
            f"states: expected finite rows of {len(STATE_FIELDS)} per start, "
            f"got shape {start.shape}"
        )
    settings = _settings(t_max, pendulum, flip_angle, rtol, atol)
    if a.shape[0] == 0:
        return np.full(0, np.inf), start.copy()
    return _integrate(a, b, start, physics, settings)


def _settings(
    t_max: float, pendulum: str, flip_angle: float, rtol: float | None, atol: float | None
) -> tuple[float, bool, bool, float, float, float]:
    watch1, watch2 = watched(pendulum)
    rtol = default_tolerance(pendulum) if rtol is None else rtol
    atol = default_tolerance(pendulum) if atol is None else atol
    for name, value in (("t_max", t_max), ("flip_angle", flip_angle), ("rtol", rtol)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name}: must be a finite number > 0, got {value!r}")
    if not any(math.isclose(flip_angle, known, rel_tol=1e-9) for known in FLIP_ANGLES):
        raise ValueError(f"flip_angle: must be pi or 2 pi, got {flip_angle!r}")
    if not (math.isfinite(atol) and atol >= 0):
        raise ValueError(f"atol: must be a finite number >= 0, got {atol!r}")
    return float(t_max), watch1, watch2, float(flip_angle), float(rtol), float(atol)


def _integrate(
    a: npt.NDArray[np.float64],
    b: npt.NDArray[np.float64],
    start: npt.NDArray[np.float64] | None,
    physics: Pendulum,
    settings: tuple[float, bool, bool, float, float, float],
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    # One integration per mirror pair: the representative's state, mirrored, is its partner's.
    ua, ub, back = mirror_unique(a, b)
    mirrored = ~((ua[back] == a) & (ub[back] == b))
    rep_start = _NO_START
    if start is not None:
        rep_start = np.empty((ua.shape[0], len(STATE_FIELDS)))
        rep_start[back] = np.where(mirrored[:, None], start * _MIRROR_SIGN, start)
    result = np.empty(ua.shape[0])
    rep_states = np.empty((ua.shape[0], len(STATE_FIELDS)))
    tau = physics.time_scale()
    flip_times_core(
        ua, ub, result, rep_states, rep_start, physics.coefficients(), *settings, 1e-2 * tau,
        0.25 * tau, _NO_STEPS,
    )  # fmt: skip
    states = rep_states[back]
    states[mirrored] *= _MIRROR_SIGN
    return result[back], states
