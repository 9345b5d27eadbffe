"""Compile a job's kernels once per machine, before its first tile, and say so in one line.

numba keeps each compiled kernel in its on-disk cache (kernels/jit.py), per CPU and numba
version, in the folder numba's rules give: NUMBA_CACHE_DIR if set, else `__pycache__` beside the
sources, else (a read-only install) the user's cache folder. A cold cache costs each kernel's
first compile; `warm_up` pays it once per machine: under a file lock in that folder the first
process compiles while the others on the host wait, then find the kernels cached and load them.

The driver calls it before a local cluster's workers start (pipeline/cli/jobs.py); every tile
task calls it too (pipeline/compute/tasks.py), which is a look into the cache's index once per
process when warm, and makes workers on other hosts compile once per host, under the same lock.
numba is imported only here, inside the functions, so importing this module stays light.

Before anything compiles or loads, `warm_up` has numba register its library in this process
(`register_numba`), which its first compile or cache load would do anyway, without the two
optional libraries numba imports then for features no kernel uses.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence

from pipeline.config import Job

__all__ = [
    "COMPILE_SECONDS",
    "LOCK_NAME",
    "announcement",
    "cold_kernels",
    "job_kernels",
    "register_numba",
    "warm_up",
]

logger = logging.getLogger(__name__)

LOCK_NAME = "dpfractal-compile.lock"
_LOCK_POLL_S = 0.1

# Rough CPU seconds of each kernel's cold compile (scripts/bench_kernel.py on the project's
# 2-core AMD EPYC, docs/explanation/kernel-performance.md): only for the announcement's
# "about"; machines differ by 3x.
COMPILE_SECONDS = {"flip_times": 20.0, "chaos_indicators": 8.0, "simulate": 2.0}

# What numba's library registration imports only for features the kernels never use: scipy's
# linear algebra, for BLAS (numba then computes np.correlate and np.convolve with its own loop
# instead of np.dot), and cffi, for calling cffi functions. They are two thirds of the
# registration's time: 0.1 s of a small job's on 2 EPYC cores (scripts/bench_startup.py).
WITHOUT = ("scipy.linalg", "cffi")
_registering = threading.Lock()

_WHAT = {
    "flip_times": "flip-time",
    "chaos_indicators": "chaos-indicator",
    "simulate": "trajectory",
}


def job_kernels(job: Job) -> tuple[str, ...]:
    """The compiled kernels a job's tiles call (its metrics' `kernels`), each once, in order."""
    from pipeline.metrics import job_metrics

    names: list[str] = []
    for metric in job_metrics(job):
        names += [name for name in metric.kernels if name not in names]
    return tuple(names)


def cold_kernels(kernels: Sequence[str]) -> list[str]:
    """Those of `kernels` neither in this process nor in numba's cache: a look, no compile."""
    from kernels import entry_points

    return [
        name
        for name in kernels
        if not entry_points.is_compiled(name) and not entry_points.is_cached(name)
    ]


def announcement(kernels: Sequence[str]) -> str:
    """The one line said before compiling `kernels`: what, once per machine and CPU, how long."""
    from kernels import entry_points

    what = " and ".join(_WHAT.get(name, name) for name in kernels)
    noun = "kernel" if len(kernels) == 1 else "kernels"
    seconds = sum(COMPILE_SECONDS.get(name, 10.0) for name in kernels)
    return (
        f"compiling the {what} {noun} for this CPU ({entry_points.cpu_name()}): once per "
        f"machine and CPU, cached in {entry_points.cache_path(kernels[0])}; about "
        f"{_rough(seconds)}"
    )


def warm_up(
    kernels: Sequence[str],
    say: Callable[[str], None] | None = None,
    lock_wait_s: float | None = None,
    here: bool = True,
) -> list[str]:
    """Make `kernels` ready in this process, compiling the cold ones once per machine.

    Cold kernels are compiled under the machine's lock after one line to `say` (default: a
    WARNING log line, which a remote worker's log shows); a process that had to wait finds them
    cached and says nothing. A lock held longer than `lock_wait_s` (default: ten times the
    kernels' rough compile time, at least 5 min) is given up on with a warning, and this process
    compiles on its own: compiling once is a saving, and a holder that hangs must not stop the
    run. `here`: this process calls the kernels next, so numba's library is registered now
    (`register_numba`) even if nothing is compiled; a driver whose workers compute leaves it.
    Returns the kernels this process compiled.
    """
    if here:
        register_numba()
    cold = cold_kernels(kernels)
    if not cold:
        return []
    register_numba()  # what a compile does first
    from kernels import entry_points

    if lock_wait_s is None:
        lock_wait_s = max(300.0, 10 * sum(COMPILE_SECONDS.get(name, 10.0) for name in cold))
    path = os.path.join(entry_points.cache_path(cold[0]), LOCK_NAME)
    with _machine_lock(path, lock_wait_s):
        cold = cold_kernels(cold)  # another process may have compiled them while we waited
        if cold:
            (say or logger.warning)(announcement(cold))
        start = time.perf_counter()
        for name in cold:
            entry_points.compile_kernel(name)
    if cold:
        logger.info("compiled %s in %.1f s", ", ".join(cold), time.perf_counter() - start)
    return cold


def register_numba() -> None:
    """Have numba register its library in this process, as its first compile or cache load
    would, but without WITHOUT: while it registers, importing them fails at once (numba goes
    without what they add); afterwards they import as usual. A library already imported, or a
    registration already made (by any jitted code), is left as it is.
    """
    with _registering:
        if "numba.np.arraymath" in sys.modules:  # registered: numba imports it to register
            return
        from numba.core.registry import cpu_target

        import kernels.jit  # noqa: F401  # its CPU features are read as numba's target is made

        blocked = [name for name in WITHOUT if name not in sys.modules]
        for name in blocked:
            sys.modules[name] = None  # type: ignore[assignment]  # import raises at once
        try:
            cpu_target.target_context.refresh()
        finally:
            for name in blocked:
                if sys.modules.get(name, ...) is None:
                    del sys.modules[name]


@contextlib.contextmanager
def _machine_lock(path: str, wait_s: float) -> Iterator[None]:
    # An advisory lock on a file in the cache folder: the processes of one host sharing that
    # cache take turns; the kernel frees it when a holder dies. No fcntl (Windows): no lock,
    # and each process compiles as before. numba writes each cache file whole (a temporary
    # file renamed), so compiling beside a holder that hangs is safe, only slower.
    try:
        import fcntl

        from pipeline.store.backend import flock_within
    except ImportError:
        yield
        return
    with open(path, "a") as handle:
        if not flock_within(handle, wait_s, _LOCK_POLL_S):
            logger.warning(
                "another process has held %s for %.0f s: compiling here without it", path, wait_s
            )
            yield
            return
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _rough(seconds: float) -> str:
    if seconds < 90:
        return f"{max(5, round(seconds / 5) * 5):.0f} s"
    return f"{round(seconds / 60):.0f} min"
