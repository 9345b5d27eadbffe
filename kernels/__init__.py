"""dpfractal's numba kernels: the double pendulum, its flips and its energy island.

Pure functions of arrays and scalars; nothing here imports dask, zarr, yaml or `pipeline`.
"""

from .dynamics import MODELS, coefficients
from .flips import PENDULUMS, energy, flip_times, never_flips
from .trajectory import simulate

KERNEL_VERSION = "1.0.0"

__all__ = [
    "KERNEL_VERSION",
    "MODELS",
    "PENDULUMS",
    "coefficients",
    "energy",
    "flip_times",
    "never_flips",
    "simulate",
]
