"""Chunks encoded here (pipeline/store/chunks.py) are zarr's own bytes: every file a tile write
leaves equals what zarr's `Array.setitem` leaves for the same values, for every kind of job."""

from __future__ import annotations

import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
import zarr
from conftest import chunk_bytes, tiny_config

import kernels
from pipeline.compute import plan_job
from pipeline.compute.sweeps import map_jobs, plan_sweep
from pipeline.compute.tasks import compute_tile
from pipeline.config import load_job
from pipeline.metrics import ArraySpec, job_metrics
from pipeline.store import (
    LocalBackend,
    StoreError,
    create_store,
    mirror_values,
    store_arrays,
    write_tile,
)
from pipeline.store.chunks import encode_chunk, read_metadata
from pipeline.tiling import Tile, plan_tiles


def _zarr_write(path: Path, tile, values, arrays, mirror=None, map_index=()) -> None:
    # The reference: the writes as zarr makes them, one `setitem` per chunk.
    for spec in arrays:
        array = zarr.open_array(path, path=spec.name, mode="r+")
        data = np.asarray(values[spec.name], dtype=spec.dtype)
        array[(*map_index, tile.rows, tile.cols)] = data
        if mirror is not None:
            array[(*map_index, mirror.rows, mirror.cols)] = mirror_values(data, spec)


def _two_stores(tmp_path: Path, **sections):
    # The same job into two stores: one written by write_tile, one by zarr.
    jobs = [load_job(tiny_config(tmp_path / f"{side}.zarr", **sections)) for side in "ab"]
    for job in jobs:
        create_store(job, kernels.KERNEL_VERSION)
    return jobs


JOBS = {
    "seed, mirrored tiles": {},
    "tiles cut at the grid's edge": {"grid": {"resolution": [30, 21], "tile": 8}},
    "chaos indicators and certainty": {
        "metrics": ["flip_time", "lyapunov", "megno", "flips", "certainty"],
        "grid": {"resolution": [16, 16], "tile": 8},
    },
    "rods, either arm": {"physics": {"model": "rod"}, "flip": {"pendulum": "either"}},
}


@pytest.mark.parametrize("sections", JOBS.values(), ids=JOBS.keys())
def test_every_file_a_job_leaves_is_the_one_zarr_writes(tmp_path: Path, sections) -> None:
    ours, theirs = _two_stores(tmp_path, **sections)
    _, _, tasks = plan_job(ours)
    assert tasks
    for task in tasks:
        values = compute_tile(ours, task.tile, job_metrics(ours))
        write_tile(ours.store, task.tile, values, store_arrays(ours), task.mirror)
        _zarr_write(theirs.store, task.tile, values, store_arrays(theirs), task.mirror)
    written = chunk_bytes(ours.store)
    assert written == chunk_bytes(theirs.store)
    assert any(key.startswith("continuation/state/") for key in written)  # swinging cells' states


def test_a_rewrite_that_empties_a_chunk_deletes_it_as_zarr_does(tmp_path: Path) -> None:
    # A tile written again with its states all NaN (an extension in which every swinging cell
    # flipped): the chunk that held them goes, in the tile and in its mirror.
    ours, theirs = _two_stores(tmp_path)
    _, _, tasks = plan_job(ours)
    arrays = store_arrays(ours)
    for task in tasks:
        values = compute_tile(ours, task.tile, job_metrics(ours))
        for job, write in ((ours, write_tile), (theirs, _zarr_write)):
            write(job.store, task.tile, values, arrays, task.mirror)
        if np.isfinite(values["continuation/state"]).any() and task.mirror is not None:
            values["continuation/state"][:] = np.nan
            values["horizon"][:] = 40.0
            before = set(chunk_bytes(ours.store))
            for job, write in ((ours, write_tile), (theirs, _zarr_write)):
                write(job.store, task.tile, values, arrays, task.mirror)
            assert len(before - set(chunk_bytes(ours.store))) == 2
            break
    else:
        pytest.fail("no mirrored tile with swinging cells")
    assert chunk_bytes(ours.store) == chunk_bytes(theirs.store)


SWEEPS = {
    "one parameter": {"physics.mass2": [0.5, 2.0]},
    "two parameters": {"physics.mass2": [0.5, 2.0], "physics.length2": [1.0, 2.0]},
}


@pytest.mark.parametrize("sweep", SWEEPS.values(), ids=SWEEPS.keys())
def test_a_sweeps_maps_are_written_at_their_index_as_zarr_writes_them(
    tmp_path: Path, sweep
) -> None:
    # Tiles of 16 (not the 12 fields of a saved state) cut at the grid's edge, under one or two
    # leading dimensions of one chunk per map.
    grid = {"resolution": [32, 26], "tile": 16}
    ours, theirs = _two_stores(tmp_path, sweep=sweep, grid=grid)
    maps = dict(map_jobs(ours))
    _, _, tasks = plan_sweep(ours)
    for task in tasks:
        tile, mirror = task.task.tile, task.task.mirror
        values = compute_tile(maps[task.map_index], tile, job_metrics(maps[task.map_index]))
        write_tile(ours.store, tile, values, store_arrays(ours), mirror, task.map_index)
        _zarr_write(theirs.store, tile, values, store_arrays(theirs), mirror, task.map_index)
    written = chunk_bytes(ours.store)
    assert {key.split("/c/")[1].split("/")[0] for key in written} == {"0", "1"}
    assert any(key.startswith("continuation/state/") for key in written)
    assert written == chunk_bytes(theirs.store)


def test_a_store_made_again_in_the_same_place_is_written_with_its_new_layout(
    tmp_path: Path,
) -> None:
    # Metadata is parsed once per process, keyed by its bytes: a store re-created at the same
    # path with other chunks is written by its new metadata, never by the old.
    path = tmp_path / "s.zarr"
    for tile_size in (8, 16):
        shutil.rmtree(path, ignore_errors=True)
        job = load_job(tiny_config(path, grid={"tile": tile_size}))
        create_store(job, kernels.KERNEL_VERSION)
        reference = load_job(
            tiny_config(tmp_path / f"ref{tile_size}.zarr", grid={"tile": tile_size})
        )
        create_store(reference, kernels.KERNEL_VERSION)
        tile = plan_tiles(job.grid)[1]
        values = compute_tile(job, tile, job_metrics(job))
        write_tile(job.store, tile, values, store_arrays(job))
        _zarr_write(reference.store, tile, values, store_arrays(reference))
        assert chunk_bytes(path) == chunk_bytes(reference.store)
        assert (zarr.open_array(path, path="status", mode="r")[tile.rows, tile.cols] > 0).all()


def test_a_mirror_of_negated_zeros_is_written_although_the_zeros_are_fill(tmp_path: Path) -> None:
    # zarr tells 0.0 from -0.0 by their bits: a chunk of +0.0 (the fill) is not stored, its
    # mirror of -0.0 is. The shortcut that skips a fill chunk's mirror must not apply here.
    spec = ArraySpec("rate", "float64", 0.0, "a rate", mirror_sign=(-1,))
    paths = [tmp_path / "ours.zarr", tmp_path / "theirs.zarr"]
    for path in paths:
        zarr.create_array(
            path, name="rate", shape=(16, 16), chunks=(8, 8), dtype="f8", fill_value=0.0
        )
    tile, mirror = Tile(0, 0, 0, 8, 0, 8), Tile(1, 1, 8, 16, 8, 16)
    values = {"rate": np.zeros((8, 8))}
    write_tile(LocalBackend(paths[0]), tile, values, [spec], mirror)
    _zarr_write(paths[1], tile, values, [spec], mirror)
    written = {str(f.relative_to(paths[0])) for f in paths[0].rglob("*") if f.is_file()}
    assert written == {"zarr.json", "rate/zarr.json", "rate/c/1/1"}
    assert (paths[0] / "rate/c/1/1").read_bytes() == (paths[1] / "rate/c/1/1").read_bytes()


def test_a_codec_that_encodes_only_on_zarrs_loop_gives_zarrs_bytes(tmp_path: Path) -> None:
    # numcodecs' wrappers have no synchronous encoding: they go through their batch call.
    from zarr.codecs.numcodecs import Zlib

    path = tmp_path / "s.zarr"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "Numcodecs codecs are not in the Zarr v3 spec"
        array = zarr.create_array(
            path, name="x", shape=(8, 8), chunks=(4, 4), dtype="f8", compressors=[Zlib(level=1)]
        )
        values = np.arange(16.0).reshape(4, 4)
        array[4:8, 0:4] = values
        (metadata,) = read_metadata(LocalBackend(path), ["x"])
        chunk = encode_chunk(metadata, "x", (1, 0), values)
    assert chunk.key == "x/c/1/0"
    assert chunk.data.to_bytes() == (path / "x/c/1/0").read_bytes()


def test_writing_to_a_folder_without_the_array_names_it(tmp_path: Path) -> None:
    with pytest.raises(StoreError, match="no array 'flip_time'"):
        read_metadata(LocalBackend(tmp_path), ["flip_time"])


def test_a_store_made_at_zarrs_default_level_is_written_on_at_its_own_level(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Stores made before tile writes moved to zstd level 1 hold level 3 (zarr's default, 0):
    # writes into them follow the store's codecs, so a resumed run keeps its bytes.
    from zarr.codecs import Crc32cCodec, ZstdCodec

    from pipeline.store import layout

    monkeypatch.setattr(layout, "chunk_codecs", lambda: (ZstdCodec(level=0), Crc32cCodec()))
    ours, theirs = _two_stores(tmp_path)
    assert zarr.open_array(ours.store, path="flip_time").compressors[0].level == 0
    _, _, tasks = plan_job(ours)
    for task in tasks[:4]:
        values = compute_tile(ours, task.tile, job_metrics(ours))
        write_tile(ours.store, task.tile, values, store_arrays(ours), task.mirror)
        _zarr_write(theirs.store, task.tile, values, store_arrays(theirs), task.mirror)
    assert chunk_bytes(ours.store) == chunk_bytes(theirs.store)
