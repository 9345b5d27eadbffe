"""dpfractal's numba kernels: the double pendulum, its flips and its energy island.

Pure functions of arrays and scalars; nothing here imports dask, zarr, yaml or `pipeline`.
"""

from .simd import prefer_full_width

prefer_full_width()

from .dynamics import MODELS, coefficients  # noqa: E402
from .flips import PENDULUMS, energy, flip_times, never_flips  # noqa: E402
from .trajectory import simulate  # noqa: E402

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
