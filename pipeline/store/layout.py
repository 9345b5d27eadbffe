"""The layout of a job's zarr v3 store, how it is created, and how it is read back.

Layout (a contract; notebooks and outside checks read it): a root group with one array per
metric array (`flip_time`: float32, NaN = pending, inf = no flip by t_max; `status`: uint8,
STATUS_* codes; `horizon`: float64, the t_max a cell's values hold to), each (theta2, theta1)
with one chunk per tile, a `continuation` group of the same shape (the saved integrator states
of cells still swinging), and the float64 coordinates `theta1`, `theta2`. Root attributes hold
the full config, the result hash, the kernel version, the units and the horizon history; they
are written at creation, and again only when an extension moves the map to a later t_max, and
consolidated so `xarray.open_zarr(path)` reads them in one go. Chunks are never consolidated,
so a reader sees every tile finished before it reads.

Every chunk carries a CRC-32C of its compressed bytes (zarr's `crc32c` codec after `zstd`), so
a truncated or bit-flipped chunk fails to decode instead of reading back as wrong numbers; stores
of format 1 (before checksums) still open, and `dpfractal verify` says they carry none.

Creation is safe to kill: the root group is first written with only a format tag, and the full
attributes (`result_hash` among them) land last, in one write of the root zarr.json together with
the consolidated metadata. A store without `result_hash` was interrupted while being created and
is created again by the next driver (tests/test_store_recovery.py).
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Callable
from datetime import UTC, datetime
from typing import TYPE_CHECKING, Any

import numpy as np

from pipeline.config import Job
from pipeline.metrics import (
    CONTINUATION,
    HORIZON,
    STATUS_MEANINGS,
    ArraySpec,
    job_metrics,
    write_order,
)
from pipeline.store.backend import StoreBackend, job_store
from pipeline.store.errors import StoreError
from pipeline.store.retries import StoreUnavailable
from pipeline.sweep_settings import sweep_dims, sweep_shape
from pipeline.tiling import axis_centres

if TYPE_CHECKING:
    import zarr
    from zarr.abc.codec import Codec

__all__ = [
    "COORDINATES",
    "CREATED_MARKER",
    "FORMAT_VERSION",
    "check_arrays",
    "chunk_codecs",
    "create_store",
    "creation_steps",
    "is_checksummed",
    "is_interrupted",
    "present_arrays",
    "read_attributes",
    "store_arrays",
    "sweep_coordinates",
]

# 3: a horizon per cell and the states of cells still swinging (a map that extends exactly);
# 2: every chunk checksummed (chunk_codecs); 1: zstd alone.
FORMAT_VERSION = 3
COORDINATES = ("theta1", "theta2")

# The attribute written last at creation: a store without it was not fully created.
CREATED_MARKER = "result_hash"


def chunk_codecs() -> tuple[Codec, ...]:
    """zstd at level 1, then a CRC-32C of the compressed bytes, checked on every read. (A
    function, so that reading a store's attributes never imports zarr.)

    Level 1 rather than zarr's default (3): on a seed-10M map's tiles it is within 0.3 % of
    the size in 60 % of the time, and compressing was the largest part of a tile's writes
    (issue 21; scripts/bench_tile_overhead.py). A store keeps the codecs it was made with, so a
    store made before writes on at its own level and resumes to the same bytes.
    """
    from zarr.codecs import Crc32cCodec, ZstdCodec

    return (ZstdCodec(level=1, checksum=False), Crc32cCodec())


def store_arrays(job: Job) -> tuple[ArraySpec, ...]:
    """The job's per-cell arrays in the order a tile writes them (the done marker last)."""
    return write_order(job_metrics(job))


def units(job: Job) -> dict[str, str]:
    """Units of the store's arrays and coordinates, for its attributes."""
    return {spec.name: spec.units for spec in store_arrays(job) if spec.units} | {
        name: "rad" for name in COORDINATES
    }


def _attributes(job: Job, kernel_version: str) -> dict[str, Any]:
    created = datetime.now(UTC).isoformat(timespec="seconds")
    return {
        "title": "double pendulum flip-time map",
        "config": job.saved_config(),  # without credentials
        "result_spec": job.result_spec(),
        "result_hash": job.result_hash(),
        "kernel_version": kernel_version,
        "units": units(job),
        "status_codes": dict(STATUS_MEANINGS),
        "dpfractal_store_format": FORMAT_VERSION,
        "created": created,
        # The t_max the map was computed to, then each extension's (pipeline/store/horizons.py).
        "horizons": [{"t_max": job.flip.t_max, "created": created}],
    }


def creation_steps(job: Job, kernel_version: str) -> list[Callable[[], None]]:
    """The writes that create the store, in order; the last one marks it created.

    A driver killed between two steps leaves a store without the marker, which `prepare_store`
    creates again.
    """
    import zarr

    store = job_store(job)
    n_rows, n_cols = job.grid.shape
    # A sweep's parameters lead, one map per chunk along them; a job without a sweep has none.
    sweep = job.sweep or {}
    lead_dims, lead_shape = sweep_dims(sweep), sweep_shape(sweep)

    def create_root() -> None:
        # A tag, which tells an interrupted creation from a foreign zarr store, and the config,
        # from which `dpfractal resume` creates an interrupted store again.
        attributes = {
            "dpfractal_store_format": FORMAT_VERSION,
            "config": job.saved_config(),
        }
        zarr.create_group(store=store.zarr_root(), attributes=attributes)

    def create_grid_array(spec: ArraySpec) -> None:
        # One chunk per tile, a cell's fields (if it has several) in it too.
        zarr.open_group(store.zarr_root(), mode="r+").create_array(
            spec.name,
            shape=(*lead_shape, n_rows, n_cols, *spec.cell_shape),
            chunks=(*(1 for _ in lead_shape), *job.grid.tile_shape, *spec.cell_shape),
            dtype=spec.dtype,
            fill_value=spec.fill_value,
            compressors=chunk_codecs(),
            dimension_names=(
                *lead_dims,
                "theta2",
                "theta1",
                *(("field",) if spec.fields else ()),
            ),
            attributes=spec.attributes(),
        )

    def create_coordinate(name: str) -> None:
        values = (axis_centres(job.grid) | sweep_coordinates(job))[name]
        coordinate = zarr.open_group(store.zarr_root(), mode="r+").create_array(
            name,
            shape=values.shape,
            chunks=values.shape,
            dtype="float64",
            fill_value=np.nan,
            compressors=chunk_codecs(),
            dimension_names=(name,),
            attributes=_coordinate_attributes(name),
        )
        coordinate[:] = values

    def consolidate() -> None:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Consolidated metadata", category=UserWarning)
            zarr.consolidate_metadata(store.zarr_root())

    def mark_created() -> None:
        # One atomic write of the root zarr.json (zarr writes a temporary file and renames it),
        # keeping the consolidated metadata read in with the group.
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Consolidated metadata", category=UserWarning)
            group = zarr.open_group(store.zarr_root(), mode="r+")
        group.update_attributes(_attributes(job, kernel_version))

    arrays = [lambda spec=spec: create_grid_array(spec) for spec in store_arrays(job)]
    names = (*COORDINATES, *lead_dims)
    coordinates = [lambda name=name: create_coordinate(name) for name in names]
    return [create_root, *arrays, *coordinates, consolidate, mark_created]


def sweep_coordinates(job: Job) -> dict[str, np.ndarray]:
    """A sweep's values along its leading dimensions (none without a sweep)."""
    sweep = job.sweep or {}
    return {
        name: np.asarray(values, dtype=np.float64)
        for name, values in zip(sweep_dims(sweep), sweep.values(), strict=True)
    }


def _coordinate_attributes(name: str) -> dict[str, str]:
    if name in COORDINATES:
        return {"units": "rad", "long_name": f"initial {name}, cell centre"}
    units = {"g": "m/s^2", "length": "m", "length2": "m", "mass": "kg", "mass2": "kg"}
    return {"units": units[name], "long_name": f"physics.{name}, swept"}


def create_store(job: Job, kernel_version: str) -> None:
    """Create the empty store for `job` at `job.store` (its folder may already exist, empty)."""
    for step in creation_steps(job, kernel_version):
        step()


def read_attributes(store: StoreBackend) -> dict[str, Any]:
    """The root group's attributes, read directly (zarr.open_group accepts a folder without)."""
    try:
        raw = store.read("zarr.json")
        if raw is None:
            raise StoreError(f"{store.location} is not a dpfractal store (no zarr.json)")
        metadata = json.loads(raw)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise StoreError(f"{store.location} is not a readable zarr store ({exc})") from None
    if not isinstance(metadata, dict) or metadata.get("node_type") != "group":
        raise StoreError(
            f"{store.location} is not a dpfractal store (its zarr.json is not a group's)"
        )
    attributes = metadata.get("attributes", {})
    return dict(attributes) if isinstance(attributes, dict) else {}


def is_interrupted(attributes: dict[str, Any]) -> bool:
    """A store whose creation started (the format tag) but never finished (no marker)."""
    return "dpfractal_store_format" in attributes and CREATED_MARKER not in attributes


def present_arrays(store: StoreBackend, job: Job) -> tuple[ArraySpec, ...]:
    """The job's arrays that a store of its format holds (format 3 added the horizon and the
    saved states), in write order."""
    specs = store_arrays(job)
    if read_attributes(store).get("dpfractal_store_format", FORMAT_VERSION) < 3:
        specs = tuple(spec for spec in specs if spec.name not in (CONTINUATION, HORIZON))
    return specs


def check_arrays(store: StoreBackend, job: Job, *, decode: bool = True) -> None:
    """StoreError unless every array of the job's layout is there (as the store's format has
    it): its metadata a zarr array's, and with `decode` opened by zarr, which checks it fully.
    Without, only the metadata's JSON is read: how `status` looks at a store without zarr.
    """
    names = [spec.name for spec in present_arrays(store, job)]
    for name in (*names, *COORDINATES):
        try:
            _open_array(store, name, decode)
        except StoreUnavailable:
            raise  # the store did not answer: nothing is known about its data
        except Exception as exc:  # noqa: BLE001 - zarr raises many kinds; all mean "damaged"
            raise StoreError(
                f"{store.location} is damaged: its {name} array cannot be read "
                f"({type(exc).__name__}: {exc}); delete the store to start over"
            ) from None


def _open_array(store: StoreBackend, name: str, decode: bool) -> None:
    if decode:
        import zarr

        zarr.open_array(store.zarr_root(read_only=True), path=name, mode="r")
        return
    raw = store.read(f"{name}/zarr.json")
    if raw is None:
        raise FileNotFoundError(f"no {name}/zarr.json")
    metadata = json.loads(raw)
    if not isinstance(metadata, dict) or metadata.get("node_type") != "array":
        raise ValueError(f"{name}/zarr.json is not an array's metadata")


def is_checksummed(array: zarr.Array) -> bool:
    """Whether the array's chunks carry a checksum that zarr checks on every read."""
    codecs = array.metadata.to_dict().get("codecs", [])
    return any(
        codec.get("name") == "crc32c"
        or (codec.get("name") == "zstd" and codec.get("configuration", {}).get("checksum"))
        for codec in codecs
    )
