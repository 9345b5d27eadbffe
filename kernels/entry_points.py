"""The compiled entry points: each public kernel's jitted core and the one signature it compiles.

Every public kernel hands its core arrays and scalars of fixed types (C-contiguous float64
arrays, float64 scalars, booleans, a 5-tuple of coefficients), so each core compiles exactly one
specialisation; `SIGNATURES` writes it down, and tests/test_entry_points.py checks that calling
the public kernel compiles exactly that one. With it, whether a kernel is in numba's on-disk
cache is a look into the cache's index (`is_cached`, no compile), and `compile_kernel` compiles
(or loads) it without running anything: what a warm-up before a run needs.

Uses numba's cache internals (`Dispatcher._cache`, its index): tests/test_entry_points.py pins
them, cold and warm.
"""

import numba
import numpy as np
from numba.core import codegen

from .chaos_core import chaos_core
from .flip_core import STATE_FIELDS, flip_times_core
from .trajectory import simulate_core

_VECTOR = np.zeros(1)
_STATES = np.zeros((1, len(STATE_FIELDS)))
_STEPS = np.zeros((1, 2), dtype=np.int64)
_COEFFS = (1.0, 1.0, 1.0, 1.0, 1.0)

# Representative arguments of each core, as its public wrapper passes them (the types matter,
# not the values): flips.flip_times / continue_flips, chaos.chaos_indicators,
# trajectory.simulate.
_ARGUMENTS = {
    "flip_times": (
        _VECTOR, _VECTOR, _VECTOR, _STATES, _STATES, _COEFFS, 1.0, True, True, 1.0, 1.0, 1.0,
        1.0, 1.0, _STEPS,
    ),
    "chaos_indicators": (
        _VECTOR, _VECTOR, _VECTOR, _VECTOR, _VECTOR, _COEFFS, 1.0, True, True, True, 1.0, 1.0,
        1.0, 1.0, 1.0, 1.0,
    ),
    "simulate": (_VECTOR, _VECTOR, _VECTOR, np.zeros((1, 1, 4)), _COEFFS, 1.0, 1.0, 1.0, 1.0),
}  # fmt: skip
CORES = {
    "flip_times": flip_times_core,
    "chaos_indicators": chaos_core,
    "simulate": simulate_core,
}
KERNELS = tuple(CORES)


def signature(kernel: str) -> tuple:
    """The numba argument types the public kernel `kernel` compiles its core for."""
    core = CORES[kernel]
    return tuple(core.typeof_pyval(value) for value in _ARGUMENTS[kernel])


def is_compiled(kernel: str) -> bool:
    """Whether this process holds the kernel's machine code already (compiled or loaded)."""
    return signature(kernel) in CORES[kernel].overloads


def is_cached(kernel: str) -> bool:
    """Whether numba's on-disk cache holds the kernel for this CPU, numba and source.

    Reads the cache's index only: no compile, no load.
    """
    core = CORES[kernel]
    cache = core._cache
    key = cache._index_key(signature(kernel), core.targetctx.codegen())
    return key in cache._cache_file._load_index()


def cache_path(kernel: str) -> str:
    """The folder numba caches the kernel in (NUMBA_CACHE_DIR, beside the sources, or the
    user cache when the sources' folder is read-only: numba's rules), made if missing."""
    locator = CORES[kernel]._cache._impl.locator
    locator.ensure_cache_path()
    return locator.get_cache_path()


def compile_kernel(kernel: str) -> None:
    """Compile the kernel's core (or load it from the cache) without running it."""
    CORES[kernel].compile(signature(kernel))


def cpu_name() -> str:
    """The CPU numba compiles for (LLVM's name for it): caches are per CPU."""
    return numba.config.CPU_NAME or codegen.ll.get_host_cpu_name()
