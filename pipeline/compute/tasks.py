"""The worker side: one task computes one tile (and its mirror) and writes it to the store.

This module is what workers import (the LocalCluster preloads it by name, `PRELOAD`; give it to
`dask worker --preload` on other hosts), so it pulls in the kernels and zarr and nothing for
drawing or the terminal. Before its kernels run, a task makes sure they are compiled once per
machine (`warm_up`): on a host whose cache is cold, one worker compiles, the others wait on the
lock and load the result; and the process's allocator keeps the memory a tile frees for the
next (`keep_freed_memory`). A worker that preloads this module registers numba's library and
loads zarr's codecs while it starts (`dask_setup`), so its first task does not pay them.
"""

from __future__ import annotations

import gc
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy.typing as npt

from pipeline.compute.memory import keep_freed_memory
from pipeline.compute.warmup import job_kernels, register_numba, warm_up
from pipeline.config import Job
from pipeline.errors import RunFailed
from pipeline.metrics import SCRATCH, Metric, compute_metric, compute_order, job_metrics
from pipeline.store import job_store, store_arrays, write_tile
from pipeline.store.chunks import load_codecs
from pipeline.tiling import Tile, TileTask, tile_centres

__all__ = ["PRELOAD", "TaskFailed", "TaskStats", "compute_task", "compute_tile", "dask_setup"]

# The module a worker imports before its first task (numba kernels included), by name: no import
# checker sees a string, so tests/test_layering.py checks that it names this module.
PRELOAD = "pipeline.compute.tasks"


def dask_setup(worker: object) -> None:
    """distributed calls this in a worker that preloads the module, before the worker joins.

    Registering numba's library (`register_numba`, 0.26 s on a 2-core EPYC) and loading zarr
    and its codecs for the writes (`load_codecs`, 0.08 s) were most of a worker's first task
    otherwise: 4 % of a 2-worker seed-10M job's worker time. Here they run with the worker's
    start-up, before any task, and once for every job the worker serves.
    Then what the worker holds after start-up is moved out of the garbage collector's sight
    (`gc.freeze`): it lives as long as the worker, and each of the ~700 collections of a
    seed-10M job's worker scanned it again (0.5 to 0.7 s of collections a worker; 0.25 s after).
    """
    register_numba()
    load_codecs()
    keep_freed_memory()
    gc.freeze()


class TaskFailed(RunFailed):
    """A tile task raised; the message names the tile and the error."""


@dataclass(frozen=True)
class TaskStats:
    """What one task did: cells written and computed, seconds in the kernel and in zarr."""

    points: int
    computed: int
    kernel_s: float
    write_s: float


def compute_tile(job: Job, tile: Tile, metrics: Sequence[Metric]) -> dict[str, npt.NDArray]:
    """Every array of `metrics` over one tile's cells, in the tile's shape.

    A metric that rejects its own output (the kernel gave NaN, which the store reads as "not
    computed") raises ValueError naming the tile, so the task fails and the tile stays pending.
    """
    theta1, theta2 = tile_centres(job.grid, tile)
    values: dict[str, npt.NDArray] = {}
    for metric in compute_order(metrics):
        try:
            values |= compute_metric(metric, job, theta1, theta2, values)
        except ValueError as exc:
            raise ValueError(
                f"tile (row {tile.row}, col {tile.col}; cells {tile.row_start}:{tile.row_stop} x "
                f"{tile.col_start}:{tile.col_stop}) not written: {exc}"
            ) from None
    # A cell of several fields keeps them on a trailing axis; scratch values are not stored.
    stored = {name: array for name, array in values.items() if not name.startswith(SCRATCH)}
    return {name: array.reshape(*tile.shape, *array.shape[1:]) for name, array in stored.items()}


def compute_task(task: TileTask, job: Job) -> TaskStats:
    """Compute one tile's metrics and write them (and the mirror's) into the job's store."""
    warm_up(job_kernels(job))  # outside the kernel's time: a compile is not the tile's work
    keep_freed_memory()
    start = time.perf_counter()
    values = compute_tile(job, task.tile, job_metrics(job))
    kernel_s = time.perf_counter() - start
    write_tile(job_store(job), task.tile, values, store_arrays(job), task.mirror)
    return TaskStats(
        points=task.points,
        computed=task.tile.size,
        kernel_s=kernel_s,
        write_s=time.perf_counter() - start - kernel_s,
    )
