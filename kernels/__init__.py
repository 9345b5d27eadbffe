"""dpfractal's numba kernels: the double pendulum, its flips and its energy island.

Pure functions of arrays and scalars; nothing here imports dask, zarr, yaml or `pipeline`.
The physics travels as one frozen `Pendulum`; the flip rule as keywords.

    state        the saved lane state's fields (no numba: the pipeline reads it at import)
    jit          the compile policy (flags, cache, vector width)
    trig         vectorizable sin/cos
    dynamics     `Pendulum`, its coefficients, the equations of motion, energy
    integrators  one Dormand-Prince 5(4) step on scalars (trajectories), the dense output
    verner7      one Verner 7(6) step on scalars (the flip-time lanes; its tableau for the chaos
                 lanes)
    dense_output Verner's 7th-order interpolant of that step (where the flips are)
    crossings    where on that interpolant an angle first reaches the flip angle
    flip_core    the jitted SIMD-lane flip-time loop
    flips        the flip rule, the island, default tolerances, `flip_times`,
                 `continue_flips` (exact horizon extension)
    starts       validated starts, mirror representatives
    trajectory   `simulate`: states at given times
    variational  the tangent (exact Jacobian) and one Verner 7(6) step of state + tangent + MEGNO
    chaos_core   the jitted SIMD-lane loop of the variational system
    chaos        `chaos_indicators`: Lyapunov exponent, MEGNO, number of flips
"""

from .state import STATE_FIELDS

# Where each public name lives. The package itself loads no numba: a name is imported on first
# use (PEP 562), so `import kernels`, its version and its state layout cost nothing to a command
# that only answers (tests/test_startup.py); the compile policy applies as kernels.jit loads.
_HOMES = {
    "CHAOS_TOLERANCE": "chaos",
    "chaos_indicators": "chaos",
    "default_renormalisation": "chaos",
    "MODELS": "dynamics",
    "Pendulum": "dynamics",
    "energy": "dynamics",
    "PENDULUMS": "rules",
    "continue_flips": "flips",
    "default_tolerance": "rules",
    "flip_times": "flips",
    "island_margin": "flips",
    "never_flips": "flips",
    "simulate": "trajectory",
}


def __getattr__(name: str) -> object:
    if name not in _HOMES:  # a submodule (`kernels.flip_core`), loaded on first use too
        try:
            return __import__(f"{__name__}.{name}", fromlist=["__name__"])
        except ModuleNotFoundError as missing:
            if missing.name != f"{__name__}.{name}":
                raise
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    home = __import__(f"{__name__}.{_HOMES[name]}", fromlist=[name])
    value = getattr(home, name)
    globals()[name] = value
    return value


# Bump whenever any result can change (a default tolerance, the method, the flip location):
# stores record it, and a store made by another version is not resumed.
# 2.0.0: the last step is no longer clipped to land on t_max (flips near t_max move by
# ~1e-10 s), so that a map extends to a later t_max exactly.
# 2.1.0: Verner's 7(6) pair replaces DP5(4) in the flip-time lanes, with new default tolerances.
# 2.2.0: flips are located on Verner's own 7th-order interpolant (flip times move by ~1e-9 s);
# the second pendulum's default tolerance is 4e-9 (was 2e-9).
# 2.3.0: the flip lanes integrate each arm's (cos, sin, omega), no trig in the step (flip times
# move by ~1e-9 s); saved states carry cos, sin and the passages over the top (kernels/state.py).
# 2.4.0: the chaos lanes step with Verner 7(6) on each arm's (cos, sin, omega), the tangent and
# MEGNO's quadratures, at a default tolerance of 3e-10 (was DP5(4) on (theta, omega) at 1e-10):
# chaos indicators change within their accuracy; flip times are unchanged.
KERNEL_VERSION = "2.4.0"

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
