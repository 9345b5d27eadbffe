"""The `dpfractal` command, in-process through `main([...])` and as a killed subprocess."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from conftest import DaskCluster, chunk_bytes, store_arrays, wait_for
from test_config import BAD_CONFIGS, expected_message

from pipeline.cli import main
from pipeline.compute import cluster
from pipeline.config import load_job
from pipeline.store import done_tiles, lock_store
from pipeline.tiling import plan_tiles

REPO = Path(__file__).parents[1]


def _files(folder: Path) -> set[Path]:
    return {path.relative_to(folder) for path in folder.rglob("*")}


@pytest.mark.parametrize("path", sorted(BAD_CONFIGS.glob("*.yaml")), ids=lambda p: p.stem)
def test_bad_config_exit_status_and_no_files(
    path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / path.name
    shutil.copy(path, config)
    assert main(["run", str(config)]) == 2
    err = capsys.readouterr().err
    assert expected_message(path) in err
    assert "Traceback" not in err
    assert _files(tmp_path) == {Path(path.name)}  # nothing created on disk


def test_run_status_rerun(write_config, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = write_config()
    assert main(["run", str(config)]) == 0
    out = capsys.readouterr().out
    assert "1,024 points" in out and "kernel" in out and "zarr writes" in out
    store = tmp_path / "job.zarr"
    assert main(["status", str(store)]) == 0
    out = capsys.readouterr().out
    assert "tiles: 16 / 16 done" in out and "points: 1,024 / 1,024" in out
    assert "state: complete" in out and "last advanced: 20" in out
    assert main(["run", str(config), "--workers", "0"]) == 0
    assert "nothing to do" in capsys.readouterr().out


def test_resume_continues_a_partial_store(
    write_config, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    store = tmp_path / "job.zarr"
    assert main(["run", str(write_config())]) == 0
    complete = chunk_bytes(store)
    # As a killed run leaves it: status chunks missing, with or without their flip times.
    shutil.rmtree(store / "status" / "c" / "0")
    shutil.rmtree(store / "flip_time" / "c" / "3")
    shutil.rmtree(store / "status" / "c" / "3")
    capsys.readouterr()
    assert main(["status", str(store)]) == 0
    out = capsys.readouterr().out
    assert "tiles: 8 / 16 done" in out and "state: incomplete, no driver" in out
    with lock_store(store):
        assert main(["status", str(store)]) == 0
    assert "state: running (a driver holds the store)" in capsys.readouterr().out
    assert main(["resume", str(store)]) == 0
    assert chunk_bytes(store) == complete


def test_mismatch_refused_with_fields(
    write_config, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["run", str(write_config())]) == 0
    before = chunk_bytes(tmp_path / "job.zarr")
    changed = write_config(flip={"t_max": 4.0, "pendulum": "either"}, store="job.zarr")
    capsys.readouterr()
    assert main(["run", str(changed)]) == 2
    err = capsys.readouterr().err
    assert "flip.t_max: store has 3.0, config has 4.0" in err
    assert "flip.pendulum: store has 'second', config has 'either'" in err
    assert "Traceback" not in err
    assert chunk_bytes(tmp_path / "job.zarr") == before
    # Execution settings may change freely.
    other_cluster = write_config(cluster={"workers": 0}, zooms={}, store="job.zarr")
    assert main(["run", str(other_cluster)]) == 0


def test_store_option(write_config, tmp_path: Path) -> None:
    assert main(["run", str(write_config()), "--store", str(tmp_path / "elsewhere.zarr")]) == 0
    assert (tmp_path / "elsewhere.zarr" / "zarr.json").is_file()
    assert not (tmp_path / "job.zarr").exists()


def test_second_driver_refused(write_config, capsys: pytest.CaptureFixture[str]) -> None:
    config = write_config()
    job = load_job(config)
    with lock_store(job.store):
        assert main(["run", str(config)]) == 2
    assert "in use by another dpfractal driver" in capsys.readouterr().err
    assert not (job.store / "zarr.json").exists()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        ([], "Usage"),
        (["run"], "Missing argument"),
        (["frobnicate"], "No such command"),
        (["run", "missing.yaml"], "cannot read the config"),
        (["status", "nowhere.zarr"], "nowhere.zarr: no such store"),
        (["resume", "nowhere.zarr"], "nowhere.zarr: no such store"),
        (["status", "."], "not a dpfractal store (no zarr.json)"),
        (["run", "a.yaml", "--workers", "-1"], "--workers"),
    ],
)
def test_usage_errors(
    argv: list[str], message: str, tmp_path: Path, monkeypatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    code = main(argv)
    captured = capsys.readouterr()
    assert code == 2
    assert message in captured.out + captured.err
    assert "Traceback" not in captured.err
    assert _files(tmp_path) == set()


def test_store_option_needs_one_config(write_config, capsys) -> None:
    a, b = write_config("a"), write_config("b")
    assert main(["run", str(a), str(b), "--store", "x.zarr"]) == 2
    assert "--store takes exactly one CONFIG" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["run", "resume", "status", "submit"])
def test_help_shows_an_example(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([command, "--help"]) == 0
    assert f"Example:  dpfractal {command} " in capsys.readouterr().out


def test_several_jobs_in_turn(write_config, tmp_path: Path) -> None:
    first, second = write_config("a"), write_config("b", flip={"t_max": 2.0})
    assert main(["run", str(first), str(second)]) == 0
    for name in ("a", "b"):
        flip, status = store_arrays(tmp_path / f"{name}.zarr")
        assert status.all()


def _driver(config: Path) -> subprocess.Popen[bytes]:
    code = "import sys; from pipeline.cli import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.Popen(
        [sys.executable, "-c", code, "run", str(config), "--workers", "0"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def test_driver_killed_and_resumed(write_config, tmp_path: Path) -> None:
    # 128 tasks (about a second on a fast core): enough that the kill lands mid-run.
    grid = {"resolution": [128, 128], "tile": 8}
    reference = write_config("reference", grid=grid, flip={"t_max": 10.0})
    assert main(["run", str(reference)]) == 0
    config = write_config("killed", grid=grid, flip={"t_max": 10.0})
    job = load_job(config)
    plan = plan_tiles(job.grid)
    driver = _driver(config)
    try:
        # A tile is done once its status chunk is in place (the folder comes before the file).
        wait_for(lambda: len(done_tiles(job.store, plan)) > 0, 60, "the first tile")
    finally:
        os.kill(driver.pid, signal.SIGKILL)
        driver.wait()
    done = done_tiles(job.store, plan)
    assert 0 < len(done) < len(plan), "kill the driver mid-run"
    assert main(["run", str(config)]) == 0
    assert chunk_bytes(job.store) == chunk_bytes(tmp_path / "reference.zarr")


def test_submit_then_status_follows(
    write_config, tmp_path: Path, dask_cluster: DaskCluster, capsys: pytest.CaptureFixture[str]
) -> None:
    config = write_config(grid={"resolution": [64, 64], "tile": 8})
    assert main(["submit", str(config), "--scheduler", dask_cluster.address]) == 0
    assert "submitted 32 tasks" in capsys.readouterr().out
    job = load_job(config)
    plan = plan_tiles(job.grid)
    # The client is gone; the cluster's tasks finish the store on their own.
    wait_for(lambda: len(done_tiles(job.store, plan)) == len(plan), 60, "the submitted job")
    assert main(["status", str(job.store)]) == 0
    assert "state: complete" in capsys.readouterr().out
    reference = write_config("reference", grid={"resolution": [64, 64], "tile": 8})
    assert main(["run", str(reference)]) == 0
    assert chunk_bytes(job.store) == chunk_bytes(tmp_path / "reference.zarr")


def test_run_on_a_scheduler(write_config, dask_cluster: DaskCluster) -> None:
    config = write_config()
    assert main(["run", str(config), "--scheduler", dask_cluster.address]) == 0
    assert store_arrays(load_job(config).store)[1].all()


def test_unreachable_scheduler(write_config, monkeypatch, capsys) -> None:
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT_S", 1)
    config = write_config()
    assert main(["run", str(config), "--scheduler", "tcp://127.0.0.1:9"]) == 1
    assert "cannot reach the scheduler" in capsys.readouterr().err


@pytest.mark.slow
def test_quickstart_under_a_minute(tmp_path: Path) -> None:
    config = yaml.safe_load((REPO / "configs" / "quickstart.yaml").read_text())
    assert config["cluster"] == {"workers": 2}
    start = time.perf_counter()
    store = tmp_path / "quickstart.zarr"
    assert main(["run", str(REPO / "configs" / "quickstart.yaml"), "--store", str(store)]) == 0
    assert time.perf_counter() - start < 45
    assert store_arrays(store)[1].all()


def test_failing_task_exits_1(write_config, tmp_path: Path, capsys) -> None:
    config = write_config()
    assert main(["run", str(config)]) == 0
    store = tmp_path / "job.zarr"
    for array in ("flip_time", "status"):
        shutil.rmtree(store / array / "c")
    (store / "flip_time" / "c").write_text("not a folder")  # every tile write now fails
    assert main(["run", str(config)]) == 1
    err = capsys.readouterr().err
    assert "failed" in err and "rerun to continue" in err and "Traceback" not in err
    (store / "flip_time" / "c").unlink()
    assert main(["run", str(config)]) == 0


def test_run_says_when_a_symmetric_window_loses_its_mirror_pairs(
    write_config, capsys: pytest.CaptureFixture[str], caplog: pytest.LogCaptureFixture
) -> None:
    config = write_config(grid={"resolution": [30, 32], "tile": 8})
    with caplog.at_level("WARNING", logger="pipeline.compute.scheduler"):
        assert main(["run", str(config)]) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if "does not divide" in line]
    assert lines == [
        "note: job.zarr: the window is symmetric about 0 but tile 8 does not divide the 30 cells "
        "along theta1 (try 6 or 10), so mirrored tiles are not paired and every tile is computed "
        "(about 2x the work)"
    ]
    assert any(
        record.levelname == "WARNING" and "tile 8 does not divide the 30 cells" in record.message
        for record in caplog.records
    )
    # A tile size that divides: pairs again, and no note.
    even = write_config("even", grid={"resolution": [30, 32], "tile": [6, 8]})
    assert main(["run", str(even)]) == 0
    assert "does not divide" not in capsys.readouterr().out
