"""Verify a store tile by tile, and recompute what is damaged.

Every chunk of a checksummed store is decoded (zarr checks its CRC-32C); each finished tile's
values are checked against each other by its metrics' own rules; a sample of tiles may be
recomputed and compared bit for bit. Tiles are checked here or on a dask cluster, like tasks.
"""

from __future__ import annotations

import functools
import hashlib
import random
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import TYPE_CHECKING, Literal

import numpy as np
import zarr

from pipeline.compute.cluster import tasks_on_scheduler
from pipeline.compute.scheduler import ProgressReporter, collect, run_tasks
from pipeline.compute.tasks import TaskStats, compute_tile
from pipeline.config import Job
from pipeline.errors import RunFailed
from pipeline.metrics import DONE_ARRAY, job_metrics, skip_mask
from pipeline.store import (
    StoreError,
    StoreUnavailable,
    clear_tiles,
    job_store,
    last_advanced,
    lock_store,
    open_store,
    read_record,
    read_tile,
    store_arrays,
    write_record,
)
from pipeline.store.layout import COORDINATES, is_checksummed, present_arrays, sweep_coordinates
from pipeline.sweep_maps import map_jobs
from pipeline.tiling import Tile, axis_centres, plan_tasks, plan_tiles, tile_centres

if TYPE_CHECKING:  # distributed is imported where a cluster is used, not to be typed
    from distributed import Client

__all__ = [
    "TileCheck",
    "VerifyReport",
    "check_tile",
    "mark_pending",
    "record_verification",
    "repair_tiles",
    "verify_job",
]

State = Literal["intact", "pending", "damaged"]


@dataclass(frozen=True)
class TileCheck:
    """What one tile's stored values are: intact, pending (not computed yet) or damaged."""

    tile: Tile
    state: State
    problems: tuple[str, ...] = ()
    recomputed: bool = False
    map_index: tuple[int, ...] = ()  # of a sweep's map (none without a sweep)

    @property
    def points(self) -> int:
        """Cells checked (for progress)."""
        return self.tile.size

    def describe(self) -> str:
        """`tile (row r, col c; cells ...): problem; problem`."""
        t = self.tile
        where = f"map {self.map_index}, " if self.map_index else ""
        where += f"tile (row {t.row}, col {t.col}; cells {t.row_start}:{t.row_stop} x "
        return where + f"{t.col_start}:{t.col_stop}): " + "; ".join(self.problems)


@dataclass(frozen=True)
class VerifyReport:
    """A whole store's verification, of the map as it was when the last tile before it landed."""

    checks: tuple[TileCheck, ...]
    checksummed: bool
    coordinate_problems: tuple[str, ...]
    map_last_advanced: datetime | None

    def tiles(self, state: State) -> list[Tile]:
        return [check.tile for check in self.checks if check.state == state]

    @property
    def damaged(self) -> list[TileCheck]:
        return [check for check in self.checks if check.state == "damaged"]

    @property
    def recomputed(self) -> int:
        return sum(check.recomputed for check in self.checks)


def check_tile(
    job: Job, tile: Tile, recompute: bool = False, map_index: tuple[int, ...] = ()
) -> TileCheck:
    """Read one tile of every array and check it (worker side); optionally recompute it.

    In a sweep's store, the tile of the map at `map_index`, checked by that map's rules.
    """
    specs = present_arrays(job_store(job), job)
    values, errors = read_tile(job_store(job), tile, specs, map_index)
    if job.sweep is not None:
        job = dict(map_jobs(job))[map_index]  # the map's own physics: its island, its values
    if errors:
        problems = tuple(f"{name} cannot be read ({error})" for name, error in errors.items())
        return TileCheck(tile, "damaged", problems, map_index=map_index)
    status = values[DONE_ARRAY]
    if not status.any():
        return TileCheck(tile, "pending", map_index=map_index)  # not computed, or stopped
    if not status.all():
        pending = (f"{int((status == 0).sum())} cells pending",)
        return TileCheck(tile, "damaged", pending, map_index=map_index)
    theta1, theta2 = tile_centres(job.grid, tile)
    problems = []
    for metric in job_metrics(job):
        if metric.check is not None:
            problems += metric.check(job, theta1, theta2, values)
    if problems or not recompute:
        state = "damaged" if problems else "intact"
        return TileCheck(tile, state, tuple(problems), map_index=map_index)
    fresh = compute_tile(job, tile, job_metrics(job))
    for spec in specs:
        stored = values[spec.name].tobytes()
        if np.asarray(fresh[spec.name], dtype=spec.dtype).tobytes() != stored:
            problems.append(f"{spec.name} differs from a fresh computation")
    state = "damaged" if problems else "intact"
    return TileCheck(tile, state, tuple(problems), recomputed=True, map_index=map_index)


def _coordinate_problems(job: Job) -> tuple[str, ...]:
    root = open_store(job_store(job)).zarr_root(read_only=True)
    problems = []
    for name, expected in (axis_centres(job.grid) | sweep_coordinates(job)).items():
        try:
            stored = np.asarray(zarr.open_array(root, path=name, mode="r")[:])
        except StoreUnavailable:
            raise  # the store did not answer: that is no damage
        except Exception as exc:  # noqa: BLE001 - any failure to decode is damage
            problems.append(f"{name} cannot be read ({type(exc).__name__}: {exc})"[:300])
            continue
        if stored.tobytes() != expected.tobytes():
            problems.append(f"{name} does not hold the grid's cell centres")
    return tuple(problems)


def _checksummed(job: Job) -> bool:
    root = open_store(job_store(job)).zarr_root(read_only=True)
    names = [spec.name for spec in present_arrays(job_store(job), job)] + list(COORDINATES)
    return all(is_checksummed(zarr.open_array(root, path=name, mode="r")) for name in names)


def verify_job(
    job: Job,
    client: Client | None = None,
    progress: ProgressReporter | None = None,
    recompute: float = 0.0,
    seed: int | None = None,
) -> VerifyReport:
    """Check every tile of the job's store (a `recompute` fraction of them recomputed too)."""
    # Every tile of every map: a job without a sweep is its one map, at index ().
    items = [(index, tile) for index, _ in map_jobs(job) for tile in plan_tiles(job.grid)]
    # Before reading anything: tiles landing during the verification are not covered by it.
    advanced = last_advanced(job_store(job))
    chosen = set(random.Random(seed).sample(items, round(recompute * len(items))))
    if progress is not None:
        progress.start(len(items), sum(tile.size for _, tile in items))
    checks = []
    if client is None:
        for index, tile in items:
            checks.append(check_tile(job, tile, (index, tile) in chosen, index))
            if progress is not None:
                progress.advance(checks[-1].points)
    else:
        store = hashlib.sha256(f"{job.store}:{job.result_hash()}".encode()).hexdigest()[:12]
        flags = [item in chosen for item in items]
        keys = [
            f"dpfractal-verify-{store}-{''.join(f'{i}-' for i in index)}{tile.row}-{tile.col}-"
            f"{'r' if flag else 'c'}"
            for (index, tile), flag in zip(items, flags, strict=True)
        ]
        check = functools.partial(check_tile, job)
        tiles, indexes = [tile for _, tile in items], [index for index, _ in items]
        futures = client.map(check, tiles, flags, indexes, key=keys, pure=False)
        checks = collect(client, futures, progress, RunFailed, job)
    return VerifyReport(
        checks=tuple(sorted(checks, key=lambda check: (check.map_index, check.tile))),
        checksummed=_checksummed(job),
        coordinate_problems=_coordinate_problems(job),
        map_last_advanced=advanced,
    )


def record_verification(job: Job, report: VerifyReport) -> None:
    """Keep the outcome in the store, for `dpfractal status` (call with the store's lock held)."""
    advanced = report.map_last_advanced
    write_record(
        job_store(job),
        "verified",
        {
            "at": datetime.now(UTC).isoformat(timespec="seconds"),
            "map_last_advanced": None if advanced is None else advanced.isoformat(),
            "tiles": len(report.checks),
            "intact": len(report.tiles("intact")),
            "pending": len(report.tiles("pending")),
            "damaged": len(report.damaged),
            "checksummed": report.checksummed,
        },
    )


def mark_pending(job: Job, report: VerifyReport) -> list[Tile]:
    """Mark the damaged tiles of a report pending and rewrite damaged coordinates.

    Call with the store's lock held. Refused while a job submitted to a cluster still has tasks
    there: they write without the lock and could land in a tile as it is cleared.
    """
    submitted = read_record(job_store(job), "submitted")
    if submitted is not None and isinstance(submitted.get("key_prefix"), str):
        left = tasks_on_scheduler(str(submitted.get("scheduler")), submitted["key_prefix"])
        if left:
            raise StoreError(
                f"{job.store}: a job submitted to {submitted.get('scheduler')} still has {left} "
                "tasks there; repair it once they are done"
            )
    tiles = [check.tile for check in report.damaged]
    for index in dict.fromkeys(check.map_index for check in report.damaged):
        damaged = [check.tile for check in report.damaged if check.map_index == index]
        clear_tiles(job_store(job), damaged, store_arrays(job), index)
    if report.coordinate_problems:
        root = open_store(job_store(job)).zarr_root()
        for name, values in (axis_centres(job.grid) | sweep_coordinates(job)).items():
            zarr.open_array(root, path=name, mode="r+")[:] = values
    return tiles


def repair_tiles(
    job: Job,
    report: VerifyReport,
    client: Client | None = None,
    progress: ProgressReporter | None = None,
) -> list[TaskStats]:
    """Compute exactly the damaged tiles of a report again (holding the store's lock)."""
    with lock_store(job_store(job)):
        tiles = mark_pending(job, report)
        if job.sweep is not None:
            from pipeline.compute.sweeps import run_sweep_tasks, sweep_tasks

            damaged = [(check.map_index, check.tile) for check in report.damaged]
            return run_sweep_tasks(job, sweep_tasks(job, damaged), client, progress)
        tasks = plan_tasks(job.grid, tiles, skip_mask(job, job_metrics(job)))
        if progress is not None:
            progress.start(len(tasks), sum(task.points for task in tasks))
        return run_tasks(job, tasks, client, progress)
