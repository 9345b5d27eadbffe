"""The compile policy of every kernel, in one place: fastmath flags, caching, vector width.

- `FLAGS` go to every `njit`: fastmath "contract" only, which lets LLVM fuse a*b+c into FMAs
  (and keeps vectorization) without the flags that break inf/NaN semantics (full fastmath makes
  `x != x` and `x == inf` always false); numpy's error model (no ZeroDivisionError checks in the
  lane loop); numba's on-disk cache, so a worker process does not compile again.
- Inlining is LLVM's, not numba's: every function is compiled once, whoever calls it, and the
  pieces of a lane loop's body (`INLINE`: the step, the right-hand side, sincos) carry LLVM's
  `alwaysinline`, so the loop still compiles to one SIMD body. numba's IR-level
  `inline="always"` (kernel 2.2.0 had 23) copied and type-inferred every callee at every call
  site again: the flip-time kernel took 208 CPU s to compile cold, now about 20 s, with the same
  machine code speed and bit-identical results (docs/explanation/kernel-performance.md).
  Functions outside the vector loops (`_locate`, the crossing search, `_load`) stay calls.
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
FLAGS = {"fastmath": FASTMATH, "error_model": "numpy", "cache": True, "forceinline": False}
# The pieces of a lane loop's body (a step, the right-hand side, sincos): numba compiles each once
# and LLVM inlines it into the loop (LLVM's `alwaysinline`), which the loop needs to vectorize.
INLINE = FLAGS | {"forceinline": True}
# A piece that only jitted code calls: numba skips its CPython wrapper, which costs about as much
# to compile as a small function itself (the chaos kernel has a dozen such pieces; kernel 2.4.0).
PIECE = INLINE | {"no_cpython_wrapper": True}


def prefer_full_width() -> None:
    """Drop LLVM's 256-bit preference unless the user set NUMBA_CPU_FEATURES themselves.

    Takes effect only if numba has not compiled anything in this process yet.
    """
    if numba.config.CPU_FEATURES is not None:
        return
    features = codegen.get_host_cpu_features()
    if "+avx512f" in features.split(","):
        numba.config.CPU_FEATURES = features + ",-prefer-256-bit"


prefer_full_width()  # before any kernel module compiles: each imports this one first
