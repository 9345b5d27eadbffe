"""Plan a job against its store and run the tile tasks here or on a dask cluster.

The dask client is made by the caller (`cluster.cluster_client`, from the command line) and
passed in; `client=None` computes the tiles here, one after another (tests, small zooms).
"""

from __future__ import annotations

import hashlib
import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import TYPE_CHECKING, Any, Protocol

import kernels
from pipeline.compute.extension import check_extension, extend_task, plan_extension
from pipeline.compute.tasks import TaskFailed, TaskStats, compute_task
from pipeline.config import Job
from pipeline.errors import SchedulerLost
from pipeline.locations import redact
from pipeline.metrics import job_metrics, skip_mask
from pipeline.store import done_tiles, job_store, lock_store, prepare_store, write_record
from pipeline.store.horizons import (
    begin_extension,
    extension_under_way,
    finish_extension,
    tile_horizons,
)
from pipeline.tiling import TileTask, lost_symmetry, pending_tiles, plan_tasks, plan_tiles

# distributed is imported where a client is used: a job small enough for this process never
# pays its import (tests/test_startup.py).
if TYPE_CHECKING:
    from distributed import Client, Future

__all__ = [
    "ProgressReporter",
    "collect",
    "RunSummary",
    "estimate_work",
    "extend_job",
    "plan_job",
    "run_job",
    "run_tasks",
    "submit_job",
    "summarize_run",
    "task_key_prefix",
]

logger = logging.getLogger(__name__)


class ProgressReporter(Protocol):
    """Hears progress: `start` once with the work planned, `advance` with each task's cells."""

    def start(self, tasks: int, points: int) -> None: ...

    def advance(self, points: int) -> None: ...


@dataclass(frozen=True)
class RunSummary:
    """One run of a job: tiles, points and where the wall time (s) went."""

    tiles_total: int
    tiles_before: int
    tasks: int
    points: int
    computed: int
    wall_s: float
    kernel_s: float
    write_s: float
    workers: int

    @property
    def capacity_s(self) -> float:
        """Worker-seconds available during the run."""
        return self.wall_s * self.workers

    @property
    def kernel_share(self) -> float:
        """Fraction of worker capacity spent in the kernel; the rest is orchestration."""
        return self.kernel_s / self.capacity_s if self.capacity_s > 0 else 0.0

    @property
    def write_share(self) -> float:
        return self.write_s / self.capacity_s if self.capacity_s > 0 else 0.0


def task_key_prefix(job: Job) -> str:
    """What the keys of one store's tile tasks start with, on any cluster."""
    # Deterministic keys: the same tile of one store submitted twice runs once on a cluster,
    # while the same job aimed at two stores stays two sets of tasks.
    store = hashlib.sha256(f"{job.store}:{job.result_hash()}".encode()).hexdigest()[:12]
    return f"dpfractal-tile-{store}-"


def _task_key(job: Job, task: TileTask, work: Callable[..., TaskStats] = compute_task) -> str:
    kind = "" if work is compute_task else "extend-"
    return f"{task_key_prefix(job)}{kind}{task.tile.row}-{task.tile.col}"


def run_tasks(
    job: Job,
    tasks: Sequence[TileTask],
    client: Client | None = None,
    progress: ProgressReporter | None = None,
    work: Callable[[TileTask, Job], TaskStats] = compute_task,
) -> list[TaskStats]:
    """Run tasks (largest first as planned) here or on `client`; return their stats.

    `work` is what a task does: `compute_task` (a tile from rest) or `extend_task`.
    """
    results = []
    if client is None:
        for task in tasks:
            try:
                results.append(work(task, job))
            except Exception as exc:
                why = redact(str(exc), dict(job.store_options))
                raise TaskFailed(f"tile {task.tile.row, task.tile.col} failed: {why}") from exc
            if progress is not None:
                progress.advance(results[-1].points)
        return results
    keys = [_task_key(job, task, work) for task in tasks]
    futures = client.map(work, tasks, job=job, key=keys, pure=False)
    return collect(client, futures, progress, TaskFailed, job)


def collect(
    client: Client,
    futures: list[Future],
    progress: ProgressReporter | None,
    failure: type[Exception],
    job: Job,
) -> list[Any]:
    """Results of futures as they finish (each with a `points` for progress), releasing each.

    The first task that raised ends it as `failure` naming the task (credentials redacted from
    its message); any exit, Ctrl-C included, cancels what is left.
    """
    from distributed import as_completed

    results = []
    try:
        for future in as_completed(futures):
            try:
                results.append(future.result())
            except Exception as exc:
                if "scheduler-connection-lost" in str(exc):
                    where = getattr(client.scheduler, "address", None) or "the scheduler"
                    raise SchedulerLost(
                        f"lost the connection to the scheduler at {where}; finished tiles are "
                        f"kept: `dpfractal resume {job.store}` (with --scheduler) continues"
                    ) from None
                why = redact(str(exc), dict(job.store_options))
                raise failure(f"task {future.key} failed: {why}") from exc
            future.release()
            if progress is not None:
                progress.advance(results[-1].points)
    except BaseException:
        client.cancel(futures)
        raise
    return results


def plan_job(job: Job) -> tuple[int, int, list[TileTask]]:
    """(tiles in the map, tiles already done, tasks for the rest), from the store on disk."""
    plan = plan_tiles(job.grid)
    done = done_tiles(job_store(job), plan)
    skip = skip_mask(job, job_metrics(job))
    return len(plan), len(done), plan_tasks(job.grid, pending_tiles(plan, done), skip)


def estimate_work(job: Job) -> float:
    """The job's integration work in cell-seconds: its cells outside the energy island (from
    the strided sample of the tile plan) times t_max. What `workers: auto` sizes a job by.
    """
    skip = skip_mask(job, job_metrics(job))
    tasks = plan_tasks(job.grid, plan_tiles(job.grid), skip)
    return sum(task.cost for task in tasks) * job.flip.t_max


def run_job(
    job: Job, client: Client | None = None, progress: ProgressReporter | None = None
) -> RunSummary:
    """Compute the job's missing tiles into its store, creating or resuming it.

    Holds the store's lock throughout. Raises StoreLocked, StoreMismatch or StoreError.
    """
    note = lost_symmetry(job.grid)
    if note is not None:
        logger.warning("%s: %s", job.store, note)
    with lock_store(job_store(job)):
        prepare_store(job, kernels.KERNEL_VERSION)
        if extension_under_way(job_store(job)) is not None:
            return _extend(job, client, progress)  # resuming an interrupted extension
        tiles_total, tiles_before, tasks = plan_job(job)
        if progress is not None:
            progress.start(len(tasks), sum(task.points for task in tasks))
        workers = 1 if client is None else max(1, sum(client.nthreads().values()))
        start = time.perf_counter()
        stats = run_tasks(job, tasks, client, progress)
        wall_s = time.perf_counter() - start
    return summarize_run(job, tiles_total, tiles_before, tasks, stats, wall_s, workers)


def extend_job(
    stored: Job,
    target: Job,
    client: Client | None = None,
    progress: ProgressReporter | None = None,
) -> RunSummary:
    """Take the finished map in `stored`'s store (the job saved there) on to `target`'s t_max,
    or finish an extension under way; the store then equals a fresh run of `target`, byte for
    byte. `target` may differ from `stored` in t_max and execution settings only.

    Holds the store's lock throughout. Raises ExtensionRefused (nothing written) when the store
    cannot be extended: incomplete, another kernel, other metrics, t_max not longer.
    """
    with lock_store(job_store(stored)):
        under_way = check_extension(stored, target, kernels.KERNEL_VERSION)
        # The stored job at the new t_max: its tile shape is the store's chunks.
        flip = stored.flip.model_copy(update={"t_max": target.flip.t_max})
        extended = stored.model_copy(update={"flip": flip})
        if under_way is None:
            begin_extension(extended, stored.flip.t_max)
        return _extend(extended, client, progress)


def _extend(job: Job, client: Client | None, progress: ProgressReporter | None) -> RunSummary:
    # The store already points at `job`; move every tile still short of its t_max, then note
    # the extension finished. Called with the lock held.
    plan = plan_tiles(job.grid)
    tasks = plan_extension(job, tile_horizons(job_store(job), plan))
    if progress is not None:
        progress.start(len(tasks), int(sum(task.cost for task in tasks)))
    workers = 1 if client is None else max(1, sum(client.nthreads().values()))
    start = time.perf_counter()
    stats = run_tasks(job, tasks, client, progress, work=extend_task)
    wall_s = time.perf_counter() - start
    finish_extension(job)
    moved = sum(1 + (task.mirror is not None) for task in tasks)
    return summarize_run(job, len(plan), len(plan) - moved, tasks, stats, wall_s, workers)


def summarize_run(
    job: Job,
    tiles_total: int,
    tiles_before: int,
    tasks: Sequence[object],
    stats: Sequence[TaskStats],
    wall_s: float,
    workers: int,
) -> RunSummary:
    """The summary of one run of `tasks` (a job's or a sweep's) from what each task did."""
    summary = RunSummary(
        tiles_total=tiles_total,
        tiles_before=tiles_before,
        tasks=len(tasks),
        points=sum(s.points for s in stats),
        computed=sum(s.computed for s in stats),
        wall_s=wall_s,
        kernel_s=sum(s.kernel_s for s in stats),
        write_s=sum(s.write_s for s in stats),
        workers=workers,
    )
    logger.info("%s: %d tasks in %.2f s", job.store, summary.tasks, summary.wall_s)
    return summary


def submit_job(job: Job, client: Client, scheduler: str) -> int:
    """Hand the job's missing tiles to the cluster and return the number of tasks submitted.

    The tasks write to the store themselves and run on after this client is gone; the store
    records the submission (`scheduler`: the address, for `dpfractal status` to ask).
    """
    with lock_store(job_store(job)):
        prepare_store(job, kernels.KERNEL_VERSION)
        _, _, tasks = plan_job(job)
        write_record(
            job_store(job),
            "submitted",
            {
                "scheduler": scheduler,
                "at": datetime.now(UTC).isoformat(timespec="seconds"),
                "tasks": len(tasks),
                "key_prefix": task_key_prefix(job),
            },
        )
    from distributed import fire_and_forget

    futures = client.map(
        compute_task, tasks, job=job, key=[_task_key(job, task) for task in tasks], pure=False
    )
    fire_and_forget(futures)
    return len(tasks)
