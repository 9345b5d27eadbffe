"""Vector width: let LLVM use all 512 bits on AVX-512 hosts.

LLVM prefers 256-bit vectors on AVX-512 CPUs by default (to spare the clock on light code). The
lane sweep is dense FMA work and runs about 25 % faster with 512-bit vectors (measured with
scripts/bench_kernel.py on this project's 2-core Xeon). Results are bit for bit the same either
way: the width changes how many lanes one instruction carries, not the arithmetic.
"""

import numba
from numba.core import codegen


def prefer_full_width() -> None:
    """Drop LLVM's 256-bit preference unless the user set NUMBA_CPU_FEATURES themselves.

    Takes effect only if numba has not compiled anything in this process yet.
    """
    if numba.config.CPU_FEATURES is not None:
        return
    features = codegen.get_host_cpu_features()
    if "+avx512f" in features.split(","):
        numba.config.CPU_FEATURES = features + ",-prefer-256-bit"
