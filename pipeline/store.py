"""The zarr v3 store of one job: layout, tile writes, completion and the driver's lock.

Layout (a contract; notebooks and outside checks read it): a root group with `flip_time`
(float32, NaN = pending, inf = no flip by t_max) and `status` (uint8, STATUS_* codes), both
(theta2, theta1) with one chunk per tile, and the float64 coordinates `theta1`, `theta2`. Root
attributes hold the full config, the result hash, the kernel version and the units; they are
written once, at creation, and consolidated so `xarray.open_zarr(path)` reads them in one go.
Chunks are never consolidated, so a reader sees every tile finished before it reads.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import warnings
from collections.abc import Iterator, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import zarr

from pipeline.config import Job, differing_fields, load_job
from pipeline.tiling import Tile, centres

__all__ = [
    "STATUS_CANNOT_FLIP",
    "STATUS_FLIPPED",
    "STATUS_NO_FLIP",
    "STATUS_PENDING",
    "StoreError",
    "StoreLocked",
    "StoreMismatch",
    "UNITS",
    "create_store",
    "done_tiles",
    "is_locked",
    "last_advanced",
    "lock_store",
    "prepare_store",
    "saved_job",
    "status_codes",
    "store_differences",
    "write_tile",
]

STATUS_PENDING = 0
STATUS_FLIPPED = 1
STATUS_NO_FLIP = 2
STATUS_CANNOT_FLIP = 3

STATUS_MEANINGS = {"0": "pending", "1": "flipped", "2": "no flip by t_max", "3": "cannot flip"}
UNITS = {"flip_time": "s", "theta1": "rad", "theta2": "rad"}
FORMAT_VERSION = 1


class StoreError(Exception):
    """A store that cannot be used for this job; the message says why."""


class StoreMismatch(StoreError):
    """The store was made by a job with other result-determining settings."""

    def __init__(self, path: Path, differences: Sequence[str]) -> None:
        self.differences = list(differences)
        listing = "\n".join(f"  {line}" for line in self.differences)
        super().__init__(
            f"{path} holds a different job; these settings differ:\n{listing}\n"
            "Use another store path, or delete the store to start over."
        )


class StoreLocked(StoreError):
    """Another driver holds the store."""


def status_codes(
    flip_time: npt.NDArray[np.float64], island: npt.NDArray[np.bool_]
) -> npt.NDArray[np.uint8]:
    """Per-cell status from flip times (s, inf = none) and the energy island mask."""
    status = np.where(np.isfinite(flip_time), STATUS_FLIPPED, STATUS_NO_FLIP).astype(np.uint8)
    status[island] = STATUS_CANNOT_FLIP
    return status


def _attributes(job: Job, kernel_version: str) -> dict[str, Any]:
    return {
        "title": "double pendulum flip-time map",
        "config": job.model_dump(mode="json"),
        "result_spec": job.result_spec(),
        "result_hash": job.result_hash(),
        "kernel_version": kernel_version,
        "units": UNITS,
        "status_codes": {
            "0": "pending",
            "1": "flipped",
            "2": "no flip by t_max",
            "3": "cannot flip",
        },
        "dpfractal_store_format": FORMAT_VERSION,
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
    }


def create_store(job: Job, kernel_version: str) -> None:
    """Create the empty store for `job` at `job.store` (its folder may already exist, empty)."""
    n_rows, n_cols = job.grid.shape
    group = zarr.create_group(store=job.store, attributes=_attributes(job, kernel_version))
    grid_arrays = {
        "flip_time": ("float32", np.float32(np.nan), "s", "first flip time"),
        "status": ("uint8", 0, None, "0 pending, 1 flipped, 2 no flip by t_max, 3 cannot flip"),
    }
    for name, (dtype, fill, units, long_name) in grid_arrays.items():
        group.create_array(
            name,
            shape=(n_rows, n_cols),
            chunks=job.grid.tile_shape,
            dtype=dtype,
            fill_value=fill,
            dimension_names=("theta2", "theta1"),
            attributes={"long_name": long_name} | ({"units": units} if units else {}),
        )
    for name, window, n in (
        ("theta1", job.grid.theta1, n_cols),
        ("theta2", job.grid.theta2, n_rows),
    ):
        coordinate = group.create_array(
            name,
            shape=(n,),
            chunks=(n,),
            dtype="float64",
            fill_value=np.nan,
            dimension_names=(name,),
            attributes={"units": "rad", "long_name": f"initial {name}, cell centre"},
        )
        coordinate[:] = centres(window, n)
    with warnings.catch_warnings():
        # zarr warns that consolidated metadata is not yet in the v3 spec; xarray reads it fine
        # and otherwise warns on every open_zarr that metadata is not consolidated.
        warnings.filterwarnings("ignore", message="Consolidated metadata", category=UserWarning)
        zarr.consolidate_metadata(job.store)


def _read_attributes(path: Path) -> dict[str, Any]:
    try:
        return dict(zarr.open_group(path, mode="r").attrs)
    except (FileNotFoundError, zarr.errors.GroupNotFoundError, ValueError) as exc:
        raise StoreError(f"{path} is not a dpfractal store ({exc})") from None


def saved_job(path: str | Path) -> Job:
    """The job saved in a store, with its store path set to where the store is now."""
    path = Path(path).resolve()
    if not (path / "zarr.json").is_file():
        raise StoreError(f"{path} is not a dpfractal store (no zarr.json)")
    attributes = _read_attributes(path)
    if "config" not in attributes:
        raise StoreError(f"{path} is a zarr store but not a dpfractal one (no config attribute)")
    config = dict(attributes["config"]) | {"store": str(path)}
    return load_job(config)


def store_differences(path: Path, job: Job, kernel_version: str) -> list[str]:
    """What would make `job` write different bytes than the job that made the store."""
    attributes = _read_attributes(path)
    saved = attributes.get("result_spec", {})
    new = job.result_spec()
    lines = [
        f"{field}: store has {_lookup(saved, field)!r}, config has {_lookup(new, field)!r}"
        for field in differing_fields(saved, new)
    ]
    chunks = tuple(zarr.open_array(path / "status", mode="r").chunks)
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


def _lookup(spec: dict[str, Any], dotted: str) -> Any:
    value: Any = spec
    for key in dotted.split("."):
        value = value.get(key) if isinstance(value, dict) else None
    return value


def prepare_store(job: Job, kernel_version: str) -> bool:
    """Create the store, or check an existing one matches; True when it was created.

    Call with the store's lock held. Raises StoreMismatch or StoreError.
    """
    path = job.store
    if (path / "zarr.json").is_file():
        differences = store_differences(path, job, kernel_version)
        if differences:
            raise StoreMismatch(path, differences)
        return False
    if path.exists() and any(path.iterdir()):
        raise StoreError(f"{path} exists, is not empty and is not a dpfractal store")
    create_store(job, kernel_version)
    return True


def write_tile(
    path: str | Path,
    tile: Tile,
    flip_time: npt.NDArray[np.floating],
    status: npt.NDArray[np.uint8],
    mirror: Tile | None = None,
) -> None:
    """Write one tile (and its point mirror, values flipped on both axes): data, then status.

    zarr's local store writes each chunk to a temporary file and renames it, so a killed
    writer leaves a chunk either old or new; writing status last means a tile whose status is
    all non-zero has its flip times in place.
    """
    flip_array = zarr.open_array(Path(path) / "flip_time", mode="r+")
    status_array = zarr.open_array(Path(path) / "status", mode="r+")
    flip32 = np.asarray(flip_time, dtype=np.float32)
    flip_array[tile.rows, tile.cols] = flip32
    if mirror is not None:
        flip_array[mirror.rows, mirror.cols] = flip32[::-1, ::-1]
    status_array[tile.rows, tile.cols] = status
    if mirror is not None:
        status_array[mirror.rows, mirror.cols] = status[::-1, ::-1]


def done_tiles(path: str | Path, plan: Sequence[Tile]) -> list[Tile]:
    """The tiles of `plan` whose status cells are all non-zero (opened fresh, sees all writes)."""
    status_array = zarr.open_array(Path(path) / "status", mode="r")
    try:
        status = status_array[:]
    except Exception:  # noqa: BLE001 - an unreadable chunk only means that tile is not done
        return [tile for tile in plan if _tile_done(status_array, tile)]
    return [tile for tile in plan if status[tile.rows, tile.cols].all()]


def _tile_done(status_array: zarr.Array, tile: Tile) -> bool:
    try:
        return bool(np.asarray(status_array[tile.rows, tile.cols]).all())
    except Exception:  # noqa: BLE001
        return False


def last_advanced(path: str | Path) -> datetime | None:
    """When a status chunk was last written (local time), or None before the first."""
    newest = None
    for folder, _, files in os.walk(Path(path) / "status" / "c"):
        for name in files:
            if not name.endswith(".partial"):  # leftovers of a killed writer
                mtime = os.stat(os.path.join(folder, name)).st_mtime
                newest = mtime if newest is None else max(newest, mtime)
    return None if newest is None else datetime.fromtimestamp(newest).astimezone()


@contextlib.contextmanager
def lock_store(path: Path) -> Iterator[None]:
    """Hold an exclusive lock on the store folder (created if missing) for one driver.

    flock on the folder itself: nothing extra lands in the store (zarr warns about foreign
    files), and the kernel drops the lock when the driver dies, even by SIGKILL.
    """
    path.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise StoreLocked(
                f"{path} is in use by another dpfractal driver; wait for it to finish "
                "(`dpfractal status` follows it) or stop it first"
            ) from None
        yield
    finally:
        os.close(fd)


def is_locked(path: Path) -> bool:
    """Whether a driver holds the store's lock now."""
    try:
        with lock_store(path):
            return False
    except StoreLocked:
        return True
