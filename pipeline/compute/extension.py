"""Extend a finished map to a later t_max: only the cells still swinging, tile by tile.

Each cell that had not flipped by the old t_max goes on from the integrator state its tile
saved (`kernels.continue_flips`), so the extended map equals a fresh run at the new t_max byte
for byte. A tile task writes flip_time, then the new states, then status, and its `horizon`
last: a driver killed at any moment leaves every tile either at the old horizon or at the new
one, and a tile whose horizon is still old goes on again from whichever states it holds (old
ones, or new ones, which give the same answer), so `dpfractal resume` finishes the job.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np
import zarr

import kernels
from pipeline.compute.memory import keep_freed_memory
from pipeline.compute.tasks import TaskStats
from pipeline.config import Job
from pipeline.errors import UserError
from pipeline.metrics import (
    CONTINUATION,
    DONE_ARRAY,
    HORIZON,
    STATUS_NO_FLIP,
    ArraySpec,
    continuation_values,
    status_codes,
)
from pipeline.store import (
    done_tiles,
    job_store,
    mirror_values,
    open_store,
    read_tile,
    store_arrays,
    write_tile,
)
from pipeline.store.horizons import extension_under_way
from pipeline.store.layout import read_attributes
from pipeline.store.prepare import differing_fields
from pipeline.tiling import TileTask, plan_tasks, plan_tiles, tile_centres

__all__ = ["ExtensionRefused", "check_extension", "extend_task", "plan_extension"]


class ExtensionRefused(UserError):
    """A store that cannot be extended to the asked t_max; the message says why and what to do."""


def check_extension(stored: Job, target: Job, kernel_version: str) -> dict[str, float] | None:
    """ExtensionRefused unless the store of `stored` can go on to `target`'s t_max; the
    extension under way there (to go on with), if any. Reads the store, writes nothing.
    """
    where = stored.store
    if stored.sweep is not None:
        raise ExtensionRefused(
            f"{where} holds a sweep, which extend cannot yet take on: run the sweep again at "
            f"t_max {target.flip.t_max:g} s into another store"
        )
    attributes = read_attributes(job_store(stored))
    under_way = extension_under_way(job_store(stored))
    if not (math.isfinite(target.flip.t_max) and target.flip.t_max > 0):
        raise ExtensionRefused(f"t_max: must be a finite number > 0, got {target.flip.t_max}")
    made_by = attributes.get("kernel_version")
    if made_by != kernel_version:
        saved = "saved no states to go on from" if _before_states(made_by) else "is not installed"
        raise ExtensionRefused(
            f"{where} was made by kernel {made_by}, which {saved}; extending it would mix two "
            f"kernels' results: recompute it at t_max {target.flip.t_max} s with `dpfractal run`"
        )
    changed = [
        field
        for field in differing_fields(stored.result_spec(), target.result_spec())
        if field != "flip.t_max"
    ]
    if changed:
        raise ExtensionRefused(
            f"{where} holds another job: {', '.join(changed)} differ; only flip.t_max may change "
            "in an extension"
        )
    if stored.metrics != ("flip_time",):
        others = ", ".join(name for name in stored.metrics if name != "flip_time")
        raise ExtensionRefused(
            f"{where} also holds {others}, which cannot be extended: recompute it at t_max "
            f"{target.flip.t_max} s with `dpfractal run`"
        )
    if under_way is not None:
        if under_way.get("to") != target.flip.t_max:
            raise ExtensionRefused(
                f"{where} is being extended to {under_way.get('to')} s: `dpfractal resume "
                f"{where}` finishes that first"
            )
        return under_way  # going on with the extension under way
    if target.flip.t_max <= stored.flip.t_max:
        raise ExtensionRefused(
            f"{where} already holds t_max {stored.flip.t_max} s; a shorter horizon needs no "
            f"integration (`dpfractal render {where} --t-max {target.flip.t_max}`)"
        )
    plan = plan_tiles(stored.grid)
    done = len(done_tiles(job_store(stored), plan))
    if done < len(plan):
        raise ExtensionRefused(
            f"{where} is incomplete ({done} of {len(plan)} tiles): `dpfractal resume {where}` "
            "finishes it, then extend it"
        )
    return None


def _before_states(version: object) -> bool:
    # Kernels before 2.0.0 clipped the last step and saved no state.
    try:
        return int(str(version).split(".")[0]) < 2
    except ValueError:
        return False


def plan_extension(job: Job, horizons: dict) -> list[TileTask]:
    """Tasks for the tiles whose horizon is short of the job's t_max, most cells to go first.

    A task's cost is its cells still swinging, the real work (the rest is copied).
    """
    todo = [tile for tile, horizon in horizons.items() if horizon != job.flip.t_max]
    status_array = zarr.open_array(
        open_store(job_store(job)).zarr_root(read_only=True), path=DONE_ARRAY
    )
    status = np.asarray(status_array[:])
    tasks = []
    for task in plan_tasks(job.grid, todo):
        going = int(np.count_nonzero(status[task.tile.rows, task.tile.cols] == STATUS_NO_FLIP))
        tasks.append(TileTask(tile=task.tile, mirror=task.mirror, cost=float(going)))
    return sorted(tasks, key=lambda task: -task.cost)


def _extension_order(arrays: Sequence[ArraySpec]) -> list[ArraySpec]:
    # flip_time, the states, status, and the horizon last: see the module docstring.
    by_name = {spec.name: spec for spec in arrays}
    return [by_name[name] for name in ("flip_time", CONTINUATION, DONE_ARRAY, HORIZON)]


def extend_task(task: TileTask, job: Job) -> TaskStats:
    """Take one tile (and its mirror) of the job's store on to the job's t_max."""
    keep_freed_memory()
    start = time.perf_counter()
    location = job_store(job)
    arrays = store_arrays(job)
    stored, errors = read_tile(location, task.tile, arrays)
    if errors:
        raise ValueError(
            f"tile {task.tile.row, task.tile.col} cannot be read ({'; '.join(errors.values())})"
        )
    theta1, theta2 = tile_centres(job.grid, task.tile)
    states = stored[CONTINUATION].reshape(-1, len(kernels.STATE_FIELDS)).copy()
    flip_time = stored["flip_time"].ravel().astype(np.float64)
    going = np.isfinite(states).all(axis=1)
    flip_time[going], states[going] = kernels.continue_flips(
        theta1[going], theta2[going], states[going], **job.kernel_kwargs()
    )
    island = kernels.never_flips(theta1, theta2, **job.island_kwargs())
    status = status_codes(flip_time, island)
    values = (
        {"flip_time": flip_time}
        | continuation_values(states, status)
        | {DONE_ARRAY: status, HORIZON: np.full(flip_time.shape, job.flip.t_max)}
    )
    kernel_s = time.perf_counter() - start
    shaped = {
        name: array.reshape(*task.tile.shape, *array.shape[1:]) for name, array in values.items()
    }
    # An array none of whose values changed (a tile with no cell still swinging, or none that
    # flipped) is not written again: the same bytes, fewer writes. In the tile and its mirror
    # both: a driver killed between the two writes of one array leaves the tile new and the
    # mirror old (tests/test_extension.py, `mirror_too`); the mirror is read only for the
    # arrays the tile already holds.
    order = _extension_order(arrays)
    new = {spec.name: np.asarray(shaped[spec.name], dtype=spec.dtype) for spec in order}
    same = [
        spec for spec in order if spec.name != HORIZON and _equal(new[spec.name], stored[spec.name])
    ]
    if same and task.mirror is not None:
        mirrored, errors = read_tile(location, task.mirror, same)
        same = [
            spec
            for spec in same
            if spec.name not in errors
            and _equal(mirror_values(new[spec.name], spec), mirrored[spec.name])
        ]
    kept = {spec.name for spec in same}
    changed = [spec for spec in order if spec.name not in kept]
    write_tile(location, task.tile, shaped, changed, task.mirror)
    return TaskStats(
        points=int(going.sum()),
        computed=int(going.sum()),
        kernel_s=kernel_s,
        write_s=time.perf_counter() - start - kernel_s,
    )


def _equal(a: np.ndarray, b: np.ndarray) -> bool:
    return np.array_equal(a, b, equal_nan=True)  # NaN is "not computed", equal to itself
