"""The one place a dask client or LocalCluster is made; the command line asks for it here."""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from typing import TYPE_CHECKING

from pipeline.cluster_settings import AUTO, Cluster
from pipeline.compute.tasks import PRELOAD
from pipeline.errors import RunFailed

if TYPE_CHECKING:
    from distributed import Client, LocalCluster

    from pipeline.config import Job

__all__ = [
    "CONNECT_TIMEOUT_S",
    "IN_PROCESS_WORK",
    "ClusterUnreachable",
    "choose_cluster",
    "cluster_client",
    "dashboard_link",
    "local_cluster",
    "quiet_dask",
    "tasks_on_scheduler",
]

# Seconds to wait for a scheduler before giving up (distributed retries refused connections).
CONNECT_TIMEOUT_S = 10
# `workers: auto` computes a job in the driver's process up to this much work, in cell-seconds
# (cells outside the island x t_max). One core integrates 50,000 to 200,000 cell-seconds a
# second (short horizons are dearer per simulated second), so this is a few seconds of kernel
# time; a LocalCluster of 2 costs about that to start and to load the kernels in its workers
# (scripts/bench_startup.py). Pinned by tests/test_cluster_choice.py.
IN_PROCESS_WORK = 500_000.0


class ClusterUnreachable(RunFailed):
    """No scheduler answered at the address given."""


@contextlib.contextmanager
def _spawn_without_main_script() -> Iterator[None]:
    """Keep spawned workers from re-running the `dpfractal` script's imports.

    multiprocessing's spawn re-executes a script `__main__` in every child; for the console
    script that imports the command line and the picture commands (datashader, matplotlib),
    seconds per worker on 2 cores. Workers need only the task module, preloaded by name.
    """
    main_module = sys.modules.get("__main__")
    path = getattr(main_module, "__file__", None)
    if main_module is None or path is None or getattr(main_module, "__spec__", None) is not None:
        yield  # `python -m ...` or an interactive session: nothing is re-executed by path
        return
    del main_module.__file__
    try:
        yield
    finally:
        main_module.__file__ = path


@contextlib.contextmanager
def _children_ignore_interrupts() -> Iterator[None]:
    """Worker processes started in here ignore SIGINT.

    Ctrl-C reaches the whole foreground process group: each worker would print its own
    KeyboardInterrupt traceback. A child inherits an ignored SIGINT (and Python then installs no
    KeyboardInterrupt handler in it); the driver, which hears it, stops the workers itself.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def quiet_dask() -> Iterator[None]:
    """Keep distributed's own log lines (task errors, cancellations, heartbeats at shutdown)
    off the terminal in this process: a failure is reported once, by the pipeline.
    """
    # distributed's config gives some children levels of their own ("distributed.client":
    # warning), so quieting the parent alone lets a lost scheduler's reconnect traceback
    # through (tests/test_cluster_faults.py). Callbacks on the client's event loop log through
    # tornado's: a Ctrl-C that lands before distributed's `sync` has made its future logs a
    # NameError from its cancel callback (tests/test_failures.py, once in a CI run).
    names = ["distributed", "tornado.application"] + [
        name for name in logging.root.manager.loggerDict if name.startswith("distributed.")
    ]
    loggers = [logging.getLogger(name) for name in names]
    levels = [logger.level for logger in loggers]
    for logger in loggers:
        logger.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for logger, level in zip(loggers, levels, strict=True):
            logger.setLevel(level)


def local_cpus() -> int:
    """The CPUs this process may run on: one LocalCluster worker each."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def choose_cluster(cluster: Cluster, jobs: Sequence[Job] = ()) -> Cluster:
    """The cluster settings with `workers: auto` decided for these jobs: in this process
    (workers 0) when their work together is at most IN_PROCESS_WORK cell-seconds, else one
    worker per CPU. Any other setting is returned as it is.
    """
    if cluster.workers != AUTO:
        return cluster
    from pipeline.compute.scheduler import estimate_work
    from pipeline.compute.sweeps import sweep_work

    work = sum(estimate_work(job) if job.sweep is None else sweep_work(job) for job in jobs)
    if jobs and work <= IN_PROCESS_WORK:
        return Cluster(workers=0)
    return Cluster(workers=local_cpus())


def local_cluster(workers: int) -> LocalCluster:
    """A LocalCluster of single-threaded worker processes, its dashboard on a free port."""
    from distributed import LocalCluster

    with _spawn_without_main_script(), _children_ignore_interrupts():
        return LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            # The dashboard (`dashboard_link`, which run and zoom print) on loopback only; the
            # default 8787 warns when another cluster holds it, and a free port never does.
            dashboard_address="127.0.0.1:0",
            # Import the task code (numba kernels included) while the cluster starts, not
            # inside the first task's timing.
            preload=[PRELOAD],
            # Workers log task errors and cancellations at ERROR and WARNING; the driver reports
            # a failed task itself, in one line (TaskFailed).
            silence_logs=logging.CRITICAL,
        )


@contextlib.contextmanager
def cluster_client(
    cluster: Cluster, started: Callable[[int, float], None] | None = None
) -> Iterator[Client | None]:
    """A dask client for the settings: None (in-process), a LocalCluster's, or a scheduler's.

    `started(workers, seconds)` hears when a LocalCluster is up; `workers: auto`, not decided
    for a job (`choose_cluster`), is one worker per CPU. Raises ClusterUnreachable.
    """
    if cluster.workers == AUTO:
        cluster = Cluster(workers=local_cpus())
    if cluster.scheduler is None and cluster.scheduler_file is None and cluster.workers == 0:
        yield None
        return
    from distributed import Client

    with quiet_dask():
        if cluster.scheduler is not None or cluster.scheduler_file is not None:
            where = cluster.scheduler or f"the address in {cluster.scheduler_file}"
            if cluster.scheduler_file is not None and not cluster.scheduler_file.is_file():
                # distributed would wait for the file forever
                raise ClusterUnreachable(f"no scheduler file at {cluster.scheduler_file}")
            try:
                if cluster.scheduler is not None:
                    client = Client(cluster.scheduler, timeout=CONNECT_TIMEOUT_S)
                else:
                    client = Client(
                        scheduler_file=str(cluster.scheduler_file), timeout=CONNECT_TIMEOUT_S
                    )
            except (OSError, TimeoutError, ValueError) as exc:  # ValueError: a malformed address
                raise ClusterUnreachable(f"cannot reach the scheduler at {where} ({exc})") from None
            with client:
                yield client
            return
        start = time.perf_counter()
        workers = int(cluster.workers or 1)
        with local_cluster(workers) as local, Client(local) as client:
            if started is not None:
                started(workers, time.perf_counter() - start)
            yield client


def dashboard_link(client: Client | None) -> str | None:
    """The dashboard of the client's scheduler, or None (no client, or no dashboard there)."""
    if client is None:
        return None
    try:
        return client.dashboard_link or None
    except (KeyError, OSError):  # a scheduler started with --no-dashboard has no such service
        return None


def tasks_on_scheduler(address: str, prefix: str, timeout_s: float = 3.0) -> int | None:
    """How many tasks with keys starting with `prefix` a scheduler holds; None: no answer."""
    from distributed import Client

    def count(dask_scheduler: object, prefix: str = prefix) -> int:
        # Runs on the scheduler (pickled by value: the scheduler need not have dpfractal).
        return sum(str(key).startswith(prefix) for key in dask_scheduler.tasks)  # type: ignore[attr-defined]

    answer: list[int] = []

    def ask() -> None:
        try:
            with Client(address, timeout=timeout_s) as client:
                answer.append(int(client.run_on_scheduler(count)))
        except (OSError, TimeoutError, ValueError):
            pass  # no answer

    # In a daemon thread, so that a scheduler that accepts but never answers cannot hang us.
    with quiet_dask():
        asking = threading.Thread(target=ask, daemon=True)
        asking.start()
        asking.join(timeout=2 * timeout_s)
    return answer[0] if answer else None
