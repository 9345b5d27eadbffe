"""Open a store for a job: create it, resume it, or refuse it; and the job a store was made by."""

from __future__ import annotations

import contextlib
import logging
import math
import shutil
from collections.abc import Mapping
from typing import Any

import numpy as np

from pipeline.config import Job, load_job
from pipeline.metrics import CONTINUATION, DONE_ARRAY
from pipeline.store.backend import LocalBackend, StoreLocation, job_store, open_store
from pipeline.store.errors import StoreError, StoreMismatch
from pipeline.store.layout import (
    CREATED_MARKER,
    check_arrays,
    create_store,
    is_interrupted,
    read_attributes,
    store_arrays,
)

__all__ = [
    "LOCK_WAIT_S",
    "check_room",
    "check_store",
    "is_locked",
    "lock_store",
    "prepare_store",
    "saved_job",
    "store_differences",
]

# How long (s) a driver waits for the store's lock: `dpfractal status` takes it for an instant to
# see whether a driver runs, and a driver starting in that instant must not refuse.
LOCK_WAIT_S = 2.0

logger = logging.getLogger(__name__)


def lock_store(
    location: StoreLocation, wait_s: float = LOCK_WAIT_S
) -> contextlib.AbstractContextManager[None]:
    """Hold the store's one-driver lock (a context manager); StoreLocked after `wait_s` (s)."""
    return open_store(location).lock(wait_s)


def is_locked(location: StoreLocation) -> bool:
    """Whether a driver holds the store's lock now (takes it for an instant if not)."""
    return open_store(location).locked()


def saved_job(location: StoreLocation, interrupted: bool = False) -> Job:
    """The job saved in a store, with its store path set to where the store is now.

    A store whose creation was interrupted is refused, saying what creates it again, unless
    `interrupted` (for `resume`, which then creates it from the config it already holds).
    """
    store = open_store(location)
    attributes = read_attributes(store)
    config = attributes.get("config")
    if is_interrupted(attributes):
        if interrupted and isinstance(config, dict):
            return load_job(dict(config) | {"store": store.location})
        again = (
            f"`dpfractal resume {store.location}` creates it again"
            if isinstance(config, dict)
            else f"`dpfractal run CONFIG --store {store.location}` with its config creates it again"
        )
        raise StoreError(
            f"{store.location} was not fully created (its first run was stopped while creating "
            f"it); {again}"
        )
    if not isinstance(config, dict):
        raise StoreError(
            f"{store.location} is a zarr store but not a dpfractal one (no config attribute)"
        )
    job = load_job(dict(config) | {"store": store.location})
    check_arrays(store, job, decode=False)  # commands that then read the arrays open them
    return job


def store_differences(job: Job, kernel_version: str) -> list[str]:
    """What would make `job` write different bytes than the job that made its store."""
    store = job_store(job)
    attributes = read_attributes(store)
    saved = attributes.get("result_spec", {})
    new = job.result_spec()
    lines = [
        f"{field}: store has {_lookup(saved, field)!r}, config has {_lookup(new, field)!r}"
        for field in differing_fields(saved, new)
    ]
    import zarr

    status = zarr.open_array(store.zarr_root(read_only=True), path=DONE_ARRAY, mode="r")
    chunks = tuple(status.chunks)[-2:]  # a sweep's leading dimensions are one map a chunk
    if chunks != job.grid.tile_shape:
        lines.append(
            f"grid.tile: store has {list(reversed(chunks))}, config has {list(job.grid.tile)}"
        )
    if attributes.get("kernel_version") != kernel_version:
        lines.append(
            f"kernel_version: store has {attributes.get('kernel_version')!r}, "
            f"installed kernel is {kernel_version!r}"
        )
    return lines


def differing_fields(old: Mapping[str, Any], new: Mapping[str, Any], prefix: str = "") -> list[str]:
    """Dotted paths where two nested result specs differ, e.g. ['flip.t_max']."""
    fields = []
    for key in sorted(set(old) | set(new)):
        path = f"{prefix}{key}"
        a, b = old.get(key), new.get(key)
        if isinstance(a, Mapping) and isinstance(b, Mapping):
            fields += differing_fields(a, b, prefix=f"{path}.")
        elif a != b:
            fields.append(path)
    return fields


def _lookup(spec: dict[str, Any], dotted: str) -> Any:
    value: Any = spec
    for key in dotted.split("."):
        value = value.get(key) if isinstance(value, dict) else None
    return value


def check_store(job: Job, kernel_version: str) -> bool:
    """Whether `job` can run on its store, without writing anything; True if it must be created.

    Raises StoreMismatch for a store of another job, StoreError for anything else that is not
    a store of this job (a file, a foreign folder, a damaged store).
    """
    store = job_store(job)
    store.check_location()
    if store.read("zarr.json") is not None:
        attributes = read_attributes(store)
        if is_interrupted(attributes):
            return True
        if CREATED_MARKER not in attributes:
            raise StoreError(
                f"{store.location} is a zarr store but not a dpfractal one (no result_hash)"
            )
        check_arrays(store, job)
        differences = store_differences(job, kernel_version)
        if differences:
            raise StoreMismatch(store.location, differences, _longer_horizon(job, differences))
        return False
    if store.exists() and any(not _is_root_leftover(name) for name in store.entries()):
        raise StoreError(f"{store.location} exists, is not empty and is not a dpfractal store")
    if job.sweep is not None:
        check_room(job)
    return True


def check_room(job: Job) -> None:
    """StoreError when a sweep's maps, uncompressed, need more than the disk has free.

    The saved integrator states are left out: NaN on every cell that flipped or cannot, they
    compress to almost nothing. Object stores are not checked (they report no free space).
    """
    store = job_store(job)
    if not isinstance(store, LocalBackend):
        return
    n_rows, n_cols = job.grid.shape
    per_cell = sum(
        np.dtype(spec.dtype).itemsize * math.prod(spec.cell_shape)
        for spec in store_arrays(job)
        if spec.name != CONTINUATION
    )
    maps = math.prod(len(values) for values in (job.sweep or {}).values())
    need = maps * n_rows * n_cols * per_cell
    folder = store.path
    while not folder.exists():
        folder = folder.parent
    free = shutil.disk_usage(folder).free
    if need > free:
        raise StoreError(
            f"sweep: {maps} maps of {n_cols} x {n_rows} cells need about {need / 1e9:,.1f} GB, "
            f"more than the {free / 1e9:,.1f} GB free at {folder}; sweep fewer values or "
            "a coarser grid"
        )


def _longer_horizon(job: Job, differences: list[str]) -> str | None:
    # Only a longer t_max: the stored map extends to it, no need to start over.
    saved = read_attributes(job_store(job)).get("result_spec", {}).get("flip", {}).get("t_max")
    if len(differences) == 1 and differences[0].startswith("flip.t_max:"):
        if isinstance(saved, int | float) and job.flip.t_max > saved:
            return (
                f"A longer horizon goes on from the stored map: dpfractal extend "
                f"{job.store} --t-max {job.flip.t_max:g}"
            )
    return None


def prepare_store(job: Job, kernel_version: str) -> bool:
    """Create the store, or check an existing one matches; True when it was created.

    A store whose creation was interrupted is emptied and created again (no tile of it can be
    trusted), as is a folder holding only a killed creation's first partial file. Call with the
    store's lock held. Raises StoreMismatch or StoreError.
    """
    if not check_store(job, kernel_version):
        return False
    store = job_store(job)
    if store.exists() and store.entries():
        if store.read("zarr.json") is not None:
            logger.warning("%s: its creation was interrupted; creating it again", store.location)
        store.clear()
    create_store(job, kernel_version)
    return True


def _is_root_leftover(name: str) -> bool:
    # zarr writes zarr.json as zarr.json.<uuid>.partial, then renames it.
    return name.startswith("zarr.json.") and name.endswith(".partial")
