"""Running jobs: values equal the kernel, tiling and workers never change the bytes, faults."""

from __future__ import annotations

import math
import os
import shutil
import signal
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from conftest import DaskCluster, chunk_bytes, store_arrays, tiny_config, wait_for

import kernels
from pipeline.compute import RunSummary, local_cluster, run_job
from pipeline.compute.tasks import PRELOAD
from pipeline.config import load_job
from pipeline.metrics import STATUS_CANNOT_FLIP, STATUS_FLIPPED, STATUS_NO_FLIP
from pipeline.store import done_tiles
from pipeline.tiling import plan_tiles


def _job(store: Path, **grid: object):
    return load_job(tiny_config(store, grid=grid) if grid else tiny_config(store))


def test_store_equals_kernel_at_coordinates(tmp_path: Path) -> None:
    job = _job(tmp_path / "s.zarr", resolution=[24, 20], tile=[8, 5])
    run_job(job)
    ds = xr.open_zarr(job.store)
    theta1, theta2 = np.meshgrid(ds.theta1.values, ds.theta2.values)
    expected = kernels.flip_times(theta1.ravel(), theta2.ravel(), **job.kernel_kwargs())
    expected = expected.reshape(theta1.shape)
    assert ds.flip_time.values.tobytes() == expected.astype(np.float32).tobytes()
    island = kernels.never_flips(theta1.ravel(), theta2.ravel(), **job.island_kwargs())
    status = ds.status.values
    assert (status[island.reshape(theta1.shape)] == STATUS_CANNOT_FLIP).all()
    assert (status[np.isfinite(expected)] == STATUS_FLIPPED).all()
    assert set(np.unique(status)) == {STATUS_FLIPPED, STATUS_NO_FLIP, STATUS_CANNOT_FLIP}


def test_tiling_never_changes_the_bytes(tmp_path: Path) -> None:
    untiled = _job(tmp_path / "whole.zarr", resolution=[32, 24], tile=[32, 24])
    run_job(untiled)
    reference = store_arrays(untiled.store)
    # Mirror pairs (8, 4 x 6), a non-dividing tile without pairs (7), and uneven tiles.
    for name, tile in [("t8", 8), ("t4x6", [4, 6]), ("t7", 7), ("t5x24", [5, 24])]:
        job = _job(tmp_path / f"{name}.zarr", resolution=[32, 24], tile=tile)
        run_job(job)
        flip, status = store_arrays(job.store)
        assert flip.tobytes() == reference[0].tobytes(), name
        assert status.tobytes() == reference[1].tobytes(), name


def test_rerun_computes_only_missing_tiles(tmp_path: Path) -> None:
    job = _job(tmp_path / "s.zarr")
    first = run_job(job)
    assert (first.tiles_total, first.tiles_before, first.tasks) == (16, 0, 8)
    before = chunk_bytes(job.store)
    shutil.rmtree(job.store / "status" / "c" / "1")  # tiles (1, *): status lost, data kept
    second = run_job(job)
    # Row 1's mirrors (row 2) are done, so each of the four tiles is computed on its own.
    assert (second.tiles_before, second.tasks, second.computed) == (12, 4, 4 * 64)
    assert chunk_bytes(job.store) == before
    assert run_job(job).tasks == 0


def test_summary_split() -> None:
    summary = RunSummary(
        tiles_total=4,
        tiles_before=0,
        tasks=2,
        points=100,
        computed=50,
        wall_s=2.0,
        kernel_s=3.0,
        write_s=0.2,
        workers=2,
    )
    assert summary.capacity_s == 4.0
    assert math.isclose(summary.kernel_share, 0.75) and math.isclose(summary.write_share, 0.05)


def test_cluster_gives_the_same_bytes_with_a_worker_killed(
    tmp_path: Path, dask_cluster: DaskCluster
) -> None:
    from distributed import Client

    config = tiny_config(tmp_path / "serial.zarr", grid={"resolution": [128, 128], "tile": 8})
    reference = load_job(config | {"flip": config["flip"] | {"t_max": 10.0}})
    run_job(reference)
    job = reference.model_copy(update={"store": tmp_path / "cluster.zarr"})
    results: list[RunSummary | BaseException] = []

    def drive() -> None:
        try:
            with Client(dask_cluster.address) as client:
                results.append(run_job(job, client))
        except BaseException as exc:  # noqa: BLE001 - re-raised in the test thread
            results.append(exc)

    driver = threading.Thread(target=drive)
    driver.start()
    # Kill one worker as soon as the first tile lands; dask must reschedule its tasks.
    wait_for(lambda: (job.store / "status" / "c").exists(), 60, "the first tile")
    victim = dask_cluster.workers[0]
    os.kill(victim.pid, signal.SIGKILL)
    victim.wait()
    plan = plan_tiles(job.grid)
    assert len(done_tiles(job.store, plan)) < len(plan), "the job ended before the kill"
    driver.join(timeout=120)
    assert not driver.is_alive()
    (summary,) = results
    if isinstance(summary, BaseException):
        raise summary
    assert summary.tasks == 128
    assert chunk_bytes(job.store) == chunk_bytes(reference.store)


@pytest.mark.parametrize("workers", [1, 2])
def test_local_cluster_worker_counts(tmp_path: Path, workers: int) -> None:
    from distributed import Client

    reference = _job(tmp_path / "serial.zarr", tile=[16, 8])
    run_job(reference)
    job = reference.model_copy(update={"store": tmp_path / "local.zarr"})
    with local_cluster(workers) as cluster, Client(cluster) as client:
        # Each worker imported the task module (and compiled kernels) before its first task.
        preloaded = client.run(lambda: PRELOAD in sys.modules)
        assert list(preloaded.values()) == [True] * workers
        summary = run_job(job, client)
    assert summary.workers == workers
    assert chunk_bytes(job.store) == chunk_bytes(reference.store)
