"""The zarr v3 store of one job: layout, tile writes, completion and the driver's lock.

Layout (a contract; notebooks and outside checks read it): a root group with `flip_time`
(float32, NaN = pending, inf = no flip by t_max) and `status` (uint8, STATUS_* codes), both
(theta2, theta1) with one chunk per tile, and the float64 coordinates `theta1`, `theta2`. Root
attributes hold the full config, the result hash, the kernel version and the units; they are
written once, at creation, and consolidated so `xarray.open_zarr(path)` reads them in one go.
Chunks are never consolidated, so a reader sees every tile finished before it reads.

Creation is safe to kill: the root group is first written with only a format tag, and the full
attributes (`result_hash` among them) land last, in one write of the root zarr.json together with
the consolidated metadata. A store without `result_hash` was interrupted while being created and
is created again by the next driver (tests/test_store_recovery.py).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import logging
import os
import shutil
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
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
    "creation_steps",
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

# The attribute written last at creation: a store without it was not fully created.
CREATED_MARKER = "result_hash"

# How long (s) a driver waits for the store's lock: `dpfractal status` takes it for an instant to
# see whether a driver runs, and a driver starting in that instant must not refuse.
LOCK_WAIT_S = 2.0
_LOCK_POLL_S = 0.02

logger = logging.getLogger(__name__)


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
    """Per-cell status from flip times (s, inf = none) and the energy island mask.

    Raises ValueError on NaN: in the store NaN means "not computed", so it has no status.
    """
    nan = np.isnan(flip_time)
    if nan.any():
        raise ValueError(
            f"the kernel returned NaN for {int(nan.sum())} of {nan.size} cells "
            "(NaN means 'not computed' in the store)"
        )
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


def creation_steps(job: Job, kernel_version: str) -> list[Callable[[], None]]:
    """The writes that create the store, in order; the last one marks it created.

    A driver killed between two steps leaves a store without the marker, which `prepare_store`
    creates again.
    """
    n_rows, n_cols = job.grid.shape
    grid_arrays = {
        "flip_time": ("float32", np.float32(np.nan), "s", "first flip time"),
        "status": ("uint8", 0, None, "0 pending, 1 flipped, 2 no flip by t_max, 3 cannot flip"),
    }

    def create_root() -> None:
        # Only a tag: it tells an interrupted creation from a foreign zarr store.
        zarr.create_group(store=job.store, attributes={"dpfractal_store_format": FORMAT_VERSION})

    def create_grid_array(name: str) -> None:
        dtype, fill, units, long_name = grid_arrays[name]
        zarr.open_group(job.store, mode="r+").create_array(
            name,
            shape=(n_rows, n_cols),
            chunks=job.grid.tile_shape,
            dtype=dtype,
            fill_value=fill,
            dimension_names=("theta2", "theta1"),
            attributes={"long_name": long_name} | ({"units": units} if units else {}),
        )

    def create_coordinate(name: str) -> None:
        window, n = (job.grid.theta1, n_cols) if name == "theta1" else (job.grid.theta2, n_rows)
        coordinate = zarr.open_group(job.store, mode="r+").create_array(
            name,
            shape=(n,),
            chunks=(n,),
            dtype="float64",
            fill_value=np.nan,
            dimension_names=(name,),
            attributes={"units": "rad", "long_name": f"initial {name}, cell centre"},
        )
        coordinate[:] = centres(window, n)

    def consolidate() -> None:
        with warnings.catch_warnings():
            # zarr warns that consolidated metadata is not yet in the v3 spec; xarray reads it
            # fine and otherwise warns on every open_zarr that metadata is not consolidated.
            warnings.filterwarnings("ignore", message="Consolidated metadata", category=UserWarning)
            zarr.consolidate_metadata(job.store)

    def mark_created() -> None:
        # One atomic write of the root zarr.json (zarr writes a temporary file and renames it),
        # keeping the consolidated metadata read in with the group.
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Consolidated metadata", category=UserWarning)
            group = zarr.open_group(job.store, mode="r+")
        group.update_attributes(_attributes(job, kernel_version))

    return [
        create_root,
        lambda: create_grid_array("flip_time"),
        lambda: create_grid_array("status"),
        lambda: create_coordinate("theta1"),
        lambda: create_coordinate("theta2"),
        consolidate,
        mark_created,
    ]


def create_store(job: Job, kernel_version: str) -> None:
    """Create the empty store for `job` at `job.store` (its folder may already exist, empty)."""
    for step in creation_steps(job, kernel_version):
        step()


def _read_attributes(path: Path) -> dict[str, Any]:
    # The root zarr.json read directly: zarr.open_group would accept a folder without one.
    try:
        metadata = json.loads((path / "zarr.json").read_text())
    except FileNotFoundError:
        raise StoreError(f"{path} is not a dpfractal store (no zarr.json)") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise StoreError(f"{path} is not a readable zarr store ({exc})") from None
    if not isinstance(metadata, dict) or metadata.get("node_type") != "group":
        raise StoreError(f"{path} is not a dpfractal store (its zarr.json is not a group's)")
    attributes = metadata.get("attributes", {})
    return dict(attributes) if isinstance(attributes, dict) else {}


def _is_interrupted(attributes: dict[str, Any]) -> bool:
    """A store whose creation started (the format tag) but never finished (no marker)."""
    return "dpfractal_store_format" in attributes and CREATED_MARKER not in attributes


def _check_arrays(path: Path) -> None:
    for name in ("flip_time", "status", "theta1", "theta2"):
        try:
            zarr.open_array(path / name, mode="r")
        except Exception as exc:  # noqa: BLE001 - zarr raises many kinds; all mean "damaged"
            raise StoreError(
                f"{path} is damaged: its {name} array cannot be read "
                f"({type(exc).__name__}: {exc}); delete the store to start over"
            ) from None


def saved_job(path: str | Path) -> Job:
    """The job saved in a store, with its store path set to where the store is now."""
    path = Path(path).resolve()
    attributes = _read_attributes(path)
    if _is_interrupted(attributes):
        raise StoreError(
            f"{path} was not fully created (its first run was stopped while creating it); "
            "`dpfractal run CONFIG` with its config creates it again"
        )
    if "config" not in attributes:
        raise StoreError(f"{path} is a zarr store but not a dpfractal one (no config attribute)")
    _check_arrays(path)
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

    A store whose creation was interrupted is emptied and created again (no tile of it can be
    trusted). Call with the store's lock held. Raises StoreMismatch or StoreError.
    """
    path = job.store
    if (path / "zarr.json").is_file():
        attributes = _read_attributes(path)
        if _is_interrupted(attributes):
            logger.warning("%s: its creation was interrupted; creating it again", path)
            _empty_folder(path)
        elif CREATED_MARKER not in attributes:
            raise StoreError(f"{path} is a zarr store but not a dpfractal one (no result_hash)")
        else:
            _check_arrays(path)
            differences = store_differences(path, job, kernel_version)
            if differences:
                raise StoreMismatch(path, differences)
            return False
    if path.exists():
        if any(not _is_root_leftover(entry) for entry in path.iterdir()):
            raise StoreError(f"{path} exists, is not empty and is not a dpfractal store")
        _empty_folder(path)  # a creation killed while writing its first file
    create_store(job, kernel_version)
    return True


def _is_root_leftover(entry: Path) -> bool:
    # zarr writes zarr.json as zarr.json.<uuid>.partial, then renames it.
    return entry.name.startswith("zarr.json.") and entry.name.endswith(".partial")


def _empty_folder(path: Path) -> None:
    # The folder itself stays: the driver's flock is on it.
    for entry in path.iterdir():
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry)
        else:
            entry.unlink()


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
def lock_store(path: Path, wait_s: float = LOCK_WAIT_S) -> Iterator[None]:
    """Hold an exclusive lock on the store folder (created if missing) for one driver.

    Waits up to `wait_s` (s) for the lock, then raises StoreLocked. flock on the folder itself:
    nothing extra lands in the store (zarr warns about foreign files), and the kernel drops the
    lock when the driver dies, even by SIGKILL.
    """
    path.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDONLY)
    try:
        deadline = time.monotonic() + wait_s
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() >= deadline:
                    raise StoreLocked(
                        f"{path} is in use by another dpfractal driver; wait for it to finish "
                        "(`dpfractal status` follows it) or stop it first"
                    ) from None
                time.sleep(_LOCK_POLL_S)
        yield
    finally:
        os.close(fd)


def is_locked(path: Path) -> bool:
    """Whether a driver holds the store's lock now (takes it for an instant if not)."""
    try:
        with lock_store(path, wait_s=0):
            return False
    except StoreLocked:
        return True
