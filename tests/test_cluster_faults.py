"""Clusters that change under a run: a scheduler that dies, workers that come and go.

Real `dask scheduler` and `dask worker` processes on 127.0.0.1 (conftest.DaskCluster), the
driver a real `dpfractal` process; every run ends with the bytes of an undisturbed one.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from conftest import DaskCluster, chunk_bytes, tiny_config, wait_for

from pipeline.cli import main
from pipeline.config import load_job
from pipeline.store import done_tiles
from pipeline.tiling import plan_tiles

DPFRACTAL = Path(sys.executable).with_name("dpfractal")
OVERRUN = Path(__file__).with_name("memory_overrun.py")
# Long enough for the cluster to change while it runs: 512 tasks, about 5 s on one worker (a
# worker joins in 2 to 3 s; the 144 tiles this once had were done before the workers joined).
GRID = {"resolution": [256, 256], "tile": 8}
FLIP = {"pendulum": "second", "angle": "pi", "t_max": 12.0}


def _config(tmp_path: Path, name: str) -> Path:
    path = tmp_path / f"{name}.yaml"
    store = tmp_path / f"{name}.zarr"
    path.write_text(yaml.safe_dump(tiny_config(store, grid=GRID, flip=FLIP)))
    return path


# Every store of this module has these tiles: planned once, not at each poll of a wait.
PLAN = plan_tiles(load_job(tiny_config("plan.zarr", grid=GRID)).grid)


def _tiles(store: Path) -> int:
    # Done tiles: their done-marker chunks (the status/c folders exist before any of them).
    return len(done_tiles(store, PLAN))


@pytest.fixture
def reference(tmp_path: Path) -> Path:
    assert main(["run", str(_config(tmp_path, "reference"))]) == 0
    return tmp_path / "reference.zarr"


def _cluster(folder: Path, workers: int = 1) -> DaskCluster:
    folder.mkdir()
    cluster = DaskCluster(folder)
    try:
        for _ in range(workers):
            cluster.add_worker()
        cluster.wait_for_workers(workers)
    except BaseException:
        cluster.close()
        raise
    return cluster


def _drive(*argv: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [str(DPFRACTAL), *argv], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )


def test_a_scheduler_killed_mid_run_is_one_line_exit_1_and_a_resume_on_a_new_one_completes(
    tmp_path: Path, reference: Path
) -> None:
    config = _config(tmp_path, "killed")
    store = tmp_path / "killed.zarr"
    first = _cluster(tmp_path / "first")
    try:
        driver = _drive("run", str(config), "--scheduler", first.address)
        wait_for(lambda: _tiles(store) >= 2, 120, "two tiles")
        scheduler = first.processes[0]
        os.killpg(scheduler.pid, signal.SIGKILL)
        scheduler.wait()
        _, err = driver.communicate(timeout=120)
    finally:
        first.close()
    assert driver.returncode == 1, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and first.address in lines[0], err
    assert "Traceback" not in err
    second = _cluster(tmp_path / "second")
    try:
        assert main(["resume", str(store), "--scheduler", second.address]) == 0
    finally:
        second.close()
    assert chunk_bytes(store) == chunk_bytes(reference)


def test_workers_that_join_and_leave_mid_run_change_nothing_in_the_result(
    tmp_path: Path, reference: Path
) -> None:
    config = _config(tmp_path, "changing")
    store = tmp_path / "changing.zarr"
    cluster = _cluster(tmp_path / "cluster")
    try:
        driver = _drive("run", str(config), "--scheduler", cluster.address)
        wait_for(lambda: _tiles(store) >= 2, 120, "two tiles")
        joined = [cluster.add_worker(), cluster.add_worker()]
        cluster.wait_for_workers(3)
        done = _tiles(store)
        wait_for(lambda: _tiles(store) >= done + 4, 120, "four more tiles")
        os.killpg(joined[0].pid, signal.SIGTERM)  # leaves gracefully: its tasks move on
        os.killpg(cluster.workers[0].pid, signal.SIGKILL)  # vanishes
        _, err = driver.communicate(timeout=300)
    finally:
        cluster.close()
    assert driver.returncode == 0, err
    assert "Traceback" not in err
    assert chunk_bytes(store) == chunk_bytes(reference)


def test_a_worker_its_nanny_ends_for_memory_is_retried_without_a_traceback(
    tmp_path: Path, reference: Path
) -> None:
    # A worker under a nanny with a 1 GiB limit whose first task makes the process hold 1.5 GiB
    # (tests/memory_overrun.py): the nanny ends it, its task runs again elsewhere or on the
    # worker the nanny starts anew, and the driver's terminal shows nothing of it.
    config = _config(tmp_path, "overrun")
    store = tmp_path / "overrun.zarr"
    marker = tmp_path / "overran"
    cluster = _cluster(tmp_path / "cluster")
    try:
        env = {"DPFRACTAL_OVERRUN_MARKER": str(marker), "DPFRACTAL_OVERRUN_BYTES": str(3 << 29)}
        options = ("--memory-limit", "1GiB", "--preload", str(OVERRUN))
        hungry = cluster.add_worker(*options, nanny=True, env=env)
        cluster.wait_for_workers(2)
        driver = _drive("run", str(config), "--scheduler", cluster.address)
        _, err = driver.communicate(timeout=300)
        log = cluster.log(hungry)
    finally:
        cluster.close()
    assert marker.exists(), "the hungry worker never started a task"
    assert "memory budget" in log and "Restarting" in log, log
    assert driver.returncode == 0, err
    assert "Traceback" not in err
    assert chunk_bytes(store) == chunk_bytes(reference)
