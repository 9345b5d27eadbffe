"""Run a sweep: the tiles of all its maps as one batch of tasks, into one store.

Each map is planned as the standalone job it equals (`map_jobs`): its own island skipped, its
own mirror pairs computed once; the tasks of all maps are then ordered together by estimated
cost, so the slow maps do not trail the batch. A task writes its tile at the map's index along
the store's leading dimensions, with the bytes the standalone job would write.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import kernels
from pipeline.compute.memory import keep_freed_memory
from pipeline.compute.scheduler import (
    ProgressReporter,
    RunSummary,
    collect,
    summarize_run,
    task_key_prefix,
)
from pipeline.compute.tasks import TaskFailed, TaskStats, compute_tile
from pipeline.compute.warmup import job_kernels, warm_up
from pipeline.config import Job
from pipeline.locations import redact
from pipeline.metrics import job_metrics, skip_mask
from pipeline.store import (
    done_tiles,
    job_store,
    lock_store,
    prepare_store,
    store_arrays,
    write_tile,
)
from pipeline.sweep_maps import map_jobs
from pipeline.tiling import Tile, TileTask, pending_tiles, plan_tasks, plan_tiles

if TYPE_CHECKING:
    from distributed import Client

__all__ = [
    "SweepTask",
    "compute_sweep_task",
    "plan_sweep",
    "run_sweep",
    "run_sweep_tasks",
    "sweep_tasks",
    "sweep_work",
]


@dataclass(frozen=True)
class SweepTask:
    """One tile task of one map of a sweep, at `map_index` along the leading dimensions."""

    map_index: tuple[int, ...]
    task: TileTask
    cost: float

    @property
    def points(self) -> int:
        return self.task.points


def _time_scale(job: Job) -> float:
    # Steps per simulated second grow as sqrt(g / l): a map with short arms or strong gravity
    # integrates more steps to the same t_max.
    physics = job.physics
    shortest = min(physics.length, physics.length2 or physics.length)
    return math.sqrt(physics.g / shortest)


def plan_sweep(job: Job) -> tuple[int, int, list[SweepTask]]:
    """(tiles in all maps, tiles already done, tasks for the rest, most expensive first)."""
    plan = plan_tiles(job.grid)
    wanted: list[tuple[tuple[int, ...], Tile]] = []
    for index, _ in map_jobs(job):
        wanted += [
            (index, tile) for tile in pending_tiles(plan, done_tiles(job_store(job), plan, index))
        ]
    total = len(plan) * len(map_jobs(job))
    return total, total - len(wanted), sweep_tasks(job, wanted)


def sweep_tasks(job: Job, tiles: Sequence[tuple[tuple[int, ...], Tile]]) -> list[SweepTask]:
    """Tasks for (map index, tile) pairs of a sweep, most expensive first: each map's mirror
    pairs among them one task, its island skipped, as its standalone job plans them."""
    tasks: list[SweepTask] = []
    for index, map_job in map_jobs(job):
        mine = [tile for where, tile in tiles if where == index]
        if not mine:
            continue
        skip = skip_mask(map_job, job_metrics(map_job))
        scale = _time_scale(map_job)
        for task in plan_tasks(map_job.grid, mine, skip):
            tasks.append(SweepTask(index, task, task.cost * scale))
    # Stable: equal costs keep map order, then each map's own plan order.
    tasks.sort(key=lambda task: -task.cost)
    return tasks


def sweep_work(job: Job) -> float:
    """The sweep's integration work in cell-seconds, as `estimate_work` counts one map's."""
    total = 0.0
    for _, map_job in map_jobs(job):
        skip = skip_mask(map_job, job_metrics(map_job))
        tasks = plan_tasks(map_job.grid, plan_tiles(map_job.grid), skip)
        total += sum(task.cost for task in tasks) * map_job.flip.t_max
    return total


def compute_sweep_task(task: SweepTask, job: Job) -> TaskStats:
    """Compute one map's tile (and its mirror) and write it at the map's index (worker side)."""
    map_job = dict(map_jobs(job))[task.map_index]
    warm_up(job_kernels(map_job))  # outside the kernel's time, as for a standalone tile
    keep_freed_memory()
    start = time.perf_counter()
    tile, mirror = task.task.tile, task.task.mirror
    values = compute_tile(map_job, tile, job_metrics(map_job))
    kernel_s = time.perf_counter() - start
    write_tile(job_store(job), tile, values, store_arrays(job), mirror, task.map_index)
    return TaskStats(
        points=task.points,
        computed=tile.size,
        kernel_s=kernel_s,
        write_s=time.perf_counter() - start - kernel_s,
    )


def _key(job: Job, task: SweepTask) -> str:
    where = "-".join(str(i) for i in (*task.map_index, task.task.tile.row, task.task.tile.col))
    return f"{task_key_prefix(job)}{where}"


def run_sweep_tasks(
    job: Job,
    tasks: Sequence[SweepTask],
    client: Client | None = None,
    progress: ProgressReporter | None = None,
) -> list[TaskStats]:
    """Run a sweep's tasks here, in order, or on `client` (one batch of futures)."""
    if client is not None:
        keys = [_key(job, task) for task in tasks]
        futures = client.map(compute_sweep_task, tasks, job=job, key=keys, pure=False)
        return collect(client, futures, progress, TaskFailed, job)
    results = []
    for task in tasks:
        try:
            results.append(compute_sweep_task(task, job))
        except Exception as exc:
            why = redact(str(exc), dict(job.store_options))
            tile = task.task.tile
            raise TaskFailed(
                f"map {task.map_index} tile {tile.row, tile.col} failed: {why}"
            ) from exc
        if progress is not None:
            progress.advance(results[-1].points)
    return results


def run_sweep(
    job: Job, client: Client | None = None, progress: ProgressReporter | None = None
) -> RunSummary:
    """Compute the sweep's missing tiles into its store, creating or resuming it (lock held)."""
    with lock_store(job_store(job)):
        prepare_store(job, kernels.KERNEL_VERSION)
        tiles_total, tiles_before, tasks = plan_sweep(job)
        if progress is not None:
            progress.start(len(tasks), sum(task.points for task in tasks))
        workers = 1 if client is None else max(1, sum(client.nthreads().values()))
        start = time.perf_counter()
        stats = run_sweep_tasks(job, tasks, client, progress)
        wall_s = time.perf_counter() - start
    return summarize_run(job, tiles_total, tiles_before, tasks, stats, wall_s, workers)
