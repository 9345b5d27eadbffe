"""The store contract: layout read through xarray, tile writes, completion and the lock."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import xarray as xr
import zarr
from conftest import tiny_config

from kernels.state import STATE_FIELDS
from pipeline.config import load_job
from pipeline.metrics import STATUS_MEANINGS
from pipeline.store import (
    StoreError,
    StoreLocked,
    StoreMismatch,
    create_store,
    done_tiles,
    is_locked,
    last_advanced,
    lock_store,
    prepare_store,
    saved_job,
    store_arrays,
    write_tile,
)
from pipeline.tiling import centres, mirror_of, plan_tiles


def _write(job, tile, flip_time, status, mirror=None) -> None:
    # A finished tile of no swinging cell: no state to keep.
    values = {
        "flip_time": flip_time,
        "continuation/state": np.full((*tile.shape, len(STATE_FIELDS)), np.nan),
        "horizon": np.full(tile.shape, job.flip.t_max),
        "status": status,
    }
    write_tile(job.store, tile, values, store_arrays(job), mirror=mirror)


@pytest.fixture
def job(tmp_path: Path):
    return load_job(tiny_config(tmp_path / "s.zarr", grid={"resolution": [32, 24], "tile": 8}))


def test_layout_through_xarray(job) -> None:
    create_store(job, "k-1")
    ds = xr.open_zarr(job.store)
    assert ds.flip_time.dims == ("theta2", "theta1") and ds.status.dims == ("theta2", "theta1")
    assert ds.flip_time.dtype == np.float32 and ds.status.dtype == np.uint8
    assert ds.flip_time.encoding["chunks"] == (8, 8)
    assert set(ds.coords) == {"theta1", "theta2"}
    # The map and its horizon; the saved states are in a group of their own.
    assert set(ds.data_vars) == {"flip_time", "horizon", "status"}
    state = zarr.open_group(job.store, mode="r")["continuation/state"]
    fields = len(STATE_FIELDS)  # 12 since kernel 2.3.0 (kernels/state.py)
    assert state.shape == (24, 32, fields) and state.chunks == (8, 8, fields)
    assert state.metadata.dimension_names == ("theta2", "theta1", "field")
    assert ds.theta1.values.tobytes() == centres(job.grid.theta1, 32).tobytes()
    assert ds.theta2.values.tobytes() == centres(job.grid.theta2, 24).tobytes()
    assert np.isnan(ds.flip_time.values).all() and (ds.status.values == 0).all()
    assert ds.attrs["result_hash"] == job.result_hash()
    assert ds.attrs["kernel_version"] == "k-1"
    assert ds.attrs["units"] == {"flip_time": "s", "horizon": "s", "theta1": "rad", "theta2": "rad"}
    assert [rung["t_max"] for rung in ds.attrs["horizons"]] == [job.flip.t_max]
    assert ds.attrs["status_codes"] == STATUS_MEANINGS
    assert ds.flip_time.attrs["units"] == "s" and ds.theta1.attrs["units"] == "rad"
    assert load_job(ds.attrs["config"]) == job


def test_saved_job_follows_a_moved_store(job, tmp_path: Path) -> None:
    create_store(job, "k-1")
    moved = tmp_path / "moved.zarr"
    job.store.rename(moved)
    assert saved_job(moved) == job.model_copy(update={"store": moved})


def test_a_tile_is_done_when_its_status_chunk_is_written(job) -> None:
    create_store(job, "k-1")
    plan = plan_tiles(job.grid)
    tile, other = plan[0], plan[5]
    mirror = mirror_of(tile, job.grid)
    flip = np.arange(64, dtype=np.float64).reshape(8, 8)
    _write(job, tile, flip, np.ones((8, 8), np.uint8), mirror=mirror)
    assert done_tiles(job.store, plan) == sorted([tile, mirror])
    group = zarr.open_group(job.store, mode="r")
    assert (group["flip_time"][mirror.rows, mirror.cols] == flip[::-1, ::-1]).all()
    # Data without its status (a writer stopped between the two) is not done.
    values = {"flip_time": flip}
    write_tile(job.store, other, values, [s for s in store_arrays(job) if s.name == "flip_time"])
    assert done_tiles(job.store, plan) == sorted([tile, mirror])


def test_a_tile_whose_data_write_fails_gets_no_done_marker(job) -> None:
    # The data arrays are written together, the marker only once all of them are in place: a
    # file where one array's chunk folder belongs makes that write fail, and the tile stays
    # pending although the other data arrays got theirs.
    create_store(job, "k-1")
    plan = plan_tiles(job.grid)
    tile = plan[0]
    horizon_chunks = job.store / "horizon" / "c"
    horizon_chunks.write_text("not a folder")
    with pytest.raises(OSError):
        _write(job, tile, np.zeros((8, 8)), np.ones((8, 8), np.uint8))
    assert done_tiles(job.store, plan) == []
    assert not (job.store / "status" / "c").exists()
    group = zarr.open_group(job.store, mode="r")
    assert (group["flip_time"][tile.rows, tile.cols] == 0).all()  # written beside the failure
    horizon_chunks.unlink()
    _write(job, tile, np.zeros((8, 8)), np.ones((8, 8), np.uint8))  # a rerun finishes it
    assert done_tiles(job.store, plan) == [tile]


def test_the_last_array_given_is_the_commit_marker_as_an_extension_needs(job) -> None:
    # An extension commits a tile with its horizon, after flip_time, the states and status
    # (pipeline/compute/extension.py): a status write that fails must leave the horizon old, or
    # the tile reads as extended with a stale status and `resume` passes it by (a SIGKILL
    # between the two writes once did that).
    create_store(job, "k-1")
    tile = plan_tiles(job.grid)[0]
    by_name = {spec.name: spec for spec in store_arrays(job)}
    order = [by_name[name] for name in ("flip_time", "continuation/state", "status", "horizon")]
    values = {
        "flip_time": np.zeros((8, 8)),
        "continuation/state": np.full((8, 8, len(STATE_FIELDS)), np.nan),
        "status": np.ones((8, 8), np.uint8),
        "horizon": np.full((8, 8), 40.0),
    }
    (job.store / "status" / "c").write_text("not a folder")
    with pytest.raises(OSError):
        write_tile(job.store, tile, values, order)
    assert not (job.store / "horizon" / "c").exists()
    (job.store / "status" / "c").unlink()
    write_tile(job.store, tile, values, order)
    assert (zarr.open_array(job.store, path="horizon", mode="r")[tile.rows, tile.cols] == 40).all()


def test_a_mirror_tile_holds_the_flipped_values_with_the_mirror_signs_and_nan_kept(job) -> None:
    # The obvious reference: flip both axes, multiply each field by its sign, keep every NaN as
    # it was (its sign bit too). Signed zeros, infinities and NaN of both signs included.
    create_store(job, "k-1")
    plan = plan_tiles(job.grid)
    tile = plan[0]
    mirror = mirror_of(tile, job.grid)
    by_name = {spec.name: spec for spec in store_arrays(job)}
    rng = np.random.default_rng(5)
    state = rng.normal(size=(*tile.shape, len(STATE_FIELDS)))
    state[state > 1.2] = np.nan
    state[state < -1.5] = -np.nan
    state[0, 0] = 0.0
    state[0, 1] = -0.0
    state[1, 0] = np.inf
    values = {
        "flip_time": rng.uniform(0, 10, tile.shape),
        "continuation/state": state,
        "horizon": np.full(tile.shape, job.flip.t_max),
        "status": np.ones(tile.shape, np.uint8),
    }
    write_tile(job.store, tile, values, store_arrays(job), mirror=mirror)
    group = zarr.open_group(job.store, mode="r")
    for name, data in values.items():
        flipped = data[::-1, ::-1].astype(by_name[name].dtype)
        sign = np.asarray(by_name[name].mirror_sign or (1,), dtype=flipped.dtype)
        expected = np.where(np.isnan(flipped), flipped, flipped * sign)
        got = np.asarray(group[name][mirror.rows, mirror.cols])
        assert got.tobytes() == np.ascontiguousarray(expected).tobytes(), name


def test_done_tiles_come_from_one_listing_and_damage_is_for_verify(job) -> None:
    # A status chunk damaged after it was written still lists as done (nothing is read per
    # tile, so status and planning stay fast on 30,000 tiles); verify reads it and says so.
    from pipeline.compute import check_tile

    create_store(job, "k-1")
    plan = plan_tiles(job.grid)
    for tile in plan[:2]:
        _write(job, tile, np.full(tile.shape, 0.5), np.ones(tile.shape, np.uint8))
    chunk = job.store / "status" / "c" / "0" / "1"
    chunk.write_bytes(chunk.read_bytes()[:5])
    assert done_tiles(job.store, plan) == plan[:2]
    assert check_tile(job, plan[1]).state == "damaged"
    assert "status cannot be read" in check_tile(job, plan[1]).problems[0]


def test_reader_sees_later_tiles(job) -> None:
    create_store(job, "k-1")
    ds = xr.open_zarr(job.store)  # opened before any tile is written
    tile = plan_tiles(job.grid)[0]
    _write(job, tile, np.full(tile.shape, 2.5), np.ones(tile.shape, np.uint8))
    assert (ds.flip_time.values[tile.rows, tile.cols] == 2.5).all()


def test_last_advanced(job) -> None:
    create_store(job, "k-1")
    assert last_advanced(job.store) is None
    tile = plan_tiles(job.grid)[0]
    _write(job, tile, np.zeros(tile.shape), np.ones(tile.shape, np.uint8))
    assert last_advanced(job.store) is not None


def test_prepare_store_refuses_another_job(job, tmp_path: Path) -> None:
    assert prepare_store(job, "k-1") is True
    assert prepare_store(job, "k-1") is False
    other = load_job(
        tiny_config(job.store, grid={"resolution": [32, 24], "tile": 8}, flip={"t_max": 4.0})
    )
    with pytest.raises(StoreMismatch) as error:
        prepare_store(other, "k-2")
    assert error.value.differences == [
        "flip.t_max: store has 3.0, config has 4.0",
        "kernel_version: store has 'k-1', installed kernel is 'k-2'",
    ]
    retiled = job.model_copy(update={"grid": job.grid.model_copy(update={"tile": (4, 4)})})
    with pytest.raises(StoreMismatch, match=r"grid.tile: store has \[8, 8\], config has \[4, 4\]"):
        prepare_store(retiled, "k-1")


def test_prepare_store_refuses_a_foreign_folder(job) -> None:
    job.store.mkdir()
    (job.store / "notes.txt").write_text("mine")
    with pytest.raises(StoreError, match="not empty"):
        prepare_store(job, "k-1")


def test_lock_is_exclusive(tmp_path: Path) -> None:
    path = tmp_path / "s.zarr"
    with lock_store(path):
        assert is_locked(path)
        with pytest.raises(StoreLocked, match="in use by another dpfractal driver"):
            with lock_store(path):
                pass
    assert not is_locked(path)
