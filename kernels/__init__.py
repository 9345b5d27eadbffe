"""dpfractal's numba kernels: the double pendulum, its flips and its energy island.

Pure functions of arrays and scalars; nothing here imports dask, zarr, yaml or `pipeline`.
The physics travels as one frozen `Pendulum`; the flip rule as keywords.

    jit          the compile policy (flags, cache, vector width)
    trig         vectorizable sin/cos
    dynamics     `Pendulum`, its coefficients, the equations of motion, energy
    integrators  one Dormand-Prince 5(4) step on scalars (trajectories), the dense output
    verner7      one Verner 7(6) step on scalars (the flip-time lanes)
    dense_output Verner's 7th-order interpolant of that step (where the flips are)
    crossings    where on that interpolant an angle first reaches the flip angle
    flip_core    the jitted SIMD-lane flip-time loop
    flips        the flip rule, the island, default tolerances, `flip_times`,
                 `continue_flips` (exact horizon extension)
    starts       validated starts, mirror representatives
    trajectory   `simulate`: states at given times
    variational  the tangent (exact Jacobian) and one DP5(4) step of state + tangent + MEGNO
    chaos_core   the jitted SIMD-lane loop of the variational system
    chaos        `chaos_indicators`: Lyapunov exponent, MEGNO, number of flips
"""

from .jit import prefer_full_width

prefer_full_width()

from .chaos import CHAOS_TOLERANCE, chaos_indicators, default_renormalisation  # noqa: E402
from .dynamics import MODELS, Pendulum, energy  # noqa: E402
from .flip_core import STATE_FIELDS  # noqa: E402
from .flips import (  # noqa: E402
    PENDULUMS,
    continue_flips,
    default_tolerance,
    flip_times,
    island_margin,
    never_flips,
)
from .trajectory import simulate  # noqa: E402

# Bump whenever any result can change (a default tolerance, the method, the flip location):
# stores record it, and a store made by another version is not resumed.
# 2.0.0: the last step is no longer clipped to land on t_max (flips near t_max move by
# ~1e-10 s), so that a map extends to a later t_max exactly.
# 2.1.0: Verner's 7(6) pair replaces DP5(4) in the flip-time lanes, with new default tolerances.
# 2.2.0: flips are located on Verner's own 7th-order interpolant (flip times move by ~1e-9 s);
# the second pendulum's default tolerance is 4e-9 (was 2e-9).
KERNEL_VERSION = "2.2.0"

__all__ = [
    "CHAOS_TOLERANCE",
    "KERNEL_VERSION",
    "MODELS",
    "PENDULUMS",
    "Pendulum",
    "STATE_FIELDS",
    "continue_flips",
    "chaos_indicators",
    "default_renormalisation",
    "default_tolerance",
    "energy",
    "flip_times",
    "island_margin",
    "never_flips",
    "simulate",
]
