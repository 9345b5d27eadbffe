"""dpfractal's numba kernels: the double pendulum, its flips and its energy island.

Pure functions of arrays and scalars; nothing here imports dask, zarr, yaml or `pipeline`.
"""

from .simd import prefer_full_width

prefer_full_width()

from .dynamics import MODELS, coefficients  # noqa: E402
from .flips import (  # noqa: E402
    PENDULUMS,
    default_tolerance,
    energy,
    flip_times,
    island_margin,
    never_flips,
)
from .trajectory import simulate  # noqa: E402

# Bump whenever any result can change (a default tolerance, the method, the flip location):
# stores record it, and a store made by another version is not resumed.
KERNEL_VERSION = "1.2.0"

__all__ = [
    "KERNEL_VERSION",
    "MODELS",
    "PENDULUMS",
    "coefficients",
    "default_tolerance",
    "energy",
    "flip_times",
    "island_margin",
    "never_flips",
    "simulate",
]
