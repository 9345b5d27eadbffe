"""The compile policy of every kernel, in one place: fastmath flags, caching, vector width.

- `FLAGS` go to every `njit`: fastmath "contract" only, which lets LLVM fuse a*b+c into FMAs
  (and keeps vectorization) without the flags that break inf/NaN semantics (full fastmath makes
  `x != x` and `x == inf` always false); numpy's error model (no ZeroDivisionError checks in the
  lane loop); numba's on-disk cache, so a worker process does not compile again.
- Hot entry points add `nogil=True` (dask threads may share a process); nothing uses
  `parallel=True`: dask supplies the parallelism, and numba's workqueue layer aborts when two
  threads enter a parallel region.
- Vector width: LLVM prefers 256-bit vectors on AVX-512 CPUs by default (to spare the clock on
  light code). The lane sweep is dense FMA work and runs about 25 % faster with 512-bit vectors
  (measured with scripts/bench_kernel.py on this project's 2-core Xeon). Results are bit for bit
  the same either way: the width changes how many lanes one instruction carries, not the
  arithmetic.
"""

import numba
from numba.core import codegen

FASTMATH = {"contract"}
FLAGS = {"fastmath": FASTMATH, "error_model": "numpy", "cache": True}


def prefer_full_width() -> None:
    """Drop LLVM's 256-bit preference unless the user set NUMBA_CPU_FEATURES themselves.

    Takes effect only if numba has not compiled anything in this process yet.
    """
    if numba.config.CPU_FEATURES is not None:
        return
    features = codegen.get_host_cpu_features()
    if "+avx512f" in features.split(","):
        numba.config.CPU_FEATURES = features + ",-prefer-256-bit"
