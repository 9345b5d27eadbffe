"""A store whose creation was interrupted, or that cannot be read, and the driver's lock wait."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
import zarr
from conftest import chunk_bytes, tiny_config, wait_for

import kernels
from pipeline.cli import main
from pipeline.config import load_job
from pipeline.store import (
    LOCK_WAIT_S,
    StoreError,
    create_store,
    creation_steps,
    lock_store,
    prepare_store,
)

GRID = {"resolution": [32, 24], "tile": 8}


def _root_metadata(path: Path) -> dict:
    metadata = json.loads((path / "zarr.json").read_text())
    # The creation time and the store's own path differ; everything else must match.
    metadata["attributes"].pop("created")
    for rung in metadata["attributes"]["horizons"]:
        rung.pop("created")
    metadata["attributes"]["config"].pop("store")
    return metadata


def _assert_same_store(store: Path, reference: Path) -> None:
    assert chunk_bytes(store) == chunk_bytes(reference)
    assert _root_metadata(store) == _root_metadata(reference)
    ds, ref = xr.open_zarr(store), xr.open_zarr(reference)
    for name in ("theta1", "theta2"):
        assert ds[name].values.tobytes() == ref[name].values.tobytes()
        assert not np.isnan(ds[name].values).any()
    assert (ds.status.values != 0).all()


@pytest.fixture
def reference(write_config) -> Path:
    config = write_config("reference", grid=GRID)
    assert main(["run", str(config)]) == 0
    return load_job(config).store


@pytest.mark.parametrize("done", range(8))
def test_run_finishes_a_store_whose_creation_was_killed(
    done: int, write_config, reference: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Every point a kill can stop creation at: the first `done` writes made, then a rerun."""
    config = write_config(grid=GRID)
    job = load_job(config)
    steps = creation_steps(job, kernels.KERNEL_VERSION)
    assert len(steps) == 9, "parametrize over every step but the last (the marker)"
    job.store.mkdir()
    for step in steps[:done]:
        step()
    # A writer killed mid-write leaves its temporary file behind.
    (job.store / "zarr.json.0123abcd.partial").write_bytes(b'{"zarr_fo')
    capsys.readouterr()
    assert main(["run", str(config)]) == 0
    err = capsys.readouterr().err
    assert "Traceback" not in err
    _assert_same_store(job.store, reference)
    assert not list(job.store.glob("*.partial"))


def test_a_killed_creation_by_sigkill_is_recreated(write_config, reference: Path) -> None:
    """A real process killed by SIGKILL in the middle of creating the store."""
    config = write_config(grid=GRID)
    job = load_job(config)
    code = (
        "import os, signal, sys, kernels\n"
        "from pipeline.config import load_job\n"
        "from pipeline.store import creation_steps, lock_store\n"
        "job = load_job(sys.argv[1])\n"
        "with lock_store(job.store):\n"
        "    for step in creation_steps(job, kernels.KERNEL_VERSION)[:6]:\n"
        "        step()\n"
        "    os.kill(os.getpid(), signal.SIGKILL)\n"
    )
    driver = subprocess.run([sys.executable, "-c", code, str(config)], check=False)
    assert driver.returncode == -signal.SIGKILL
    assert (job.store / "status" / "zarr.json").is_file()
    assert not (job.store / "theta2").exists()  # killed before theta2's coordinates
    assert main(["status", str(job.store)]) == 2  # not a finished store: a message, no traceback
    assert main(["run", str(config)]) == 0
    _assert_same_store(job.store, reference)


def test_resume_creates_an_interrupted_store_again_from_its_saved_config(
    write_config, reference: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    job = load_job(write_config(grid=GRID))
    job.store.mkdir()
    creation_steps(job, kernels.KERNEL_VERSION)[0]()  # the tag and the config, nothing more
    capsys.readouterr()
    assert main(["status", str(job.store)]) == 2
    err = capsys.readouterr().err
    assert f"`dpfractal resume {job.store}` creates it again" in err
    assert "Traceback" not in err
    assert main(["resume", str(job.store)]) == 0
    _assert_same_store(job.store, reference)


def test_an_interrupted_store_without_its_config_says_exactly_what_to_run(
    write_config, capsys: pytest.CaptureFixture[str]
) -> None:
    # Stores created before the config was saved with the first write hold only the tag.
    job = load_job(write_config(grid=GRID))
    zarr.create_group(store=job.store, attributes={"dpfractal_store_format": 1})
    capsys.readouterr()
    for command in ("status", "resume"):
        assert main([command, str(job.store)]) == 2
        err = capsys.readouterr().err
        assert f"`dpfractal run CONFIG --store {job.store}` with its config creates it again" in err
        assert "Traceback" not in err and len(err.splitlines()) == 1


def test_a_foreign_zarr_group_is_never_emptied(tmp_path: Path) -> None:
    job = load_job(tiny_config(tmp_path / "theirs.zarr", grid=GRID))
    zarr.create_group(store=job.store, attributes={"owner": "someone else"})
    with pytest.raises(StoreError, match="not a dpfractal one"):
        prepare_store(job, kernels.KERNEL_VERSION)
    assert json.loads((job.store / "zarr.json").read_text())["attributes"] == {
        "owner": "someone else"
    }


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        ("torn root", "not a readable zarr store"),
        ("no status array", "its status array cannot be read"),
        ("torn status metadata", "its status array cannot be read"),
        ("no theta2 array", "its theta2 array cannot be read"),
        ("root is an array's", "not a dpfractal store"),
    ],
)
def test_an_unreadable_store_is_a_message_not_a_traceback(
    damage: str, message: str, write_config, capsys: pytest.CaptureFixture[str]
) -> None:
    config = write_config(grid=GRID)
    job = load_job(config)
    create_store(job, kernels.KERNEL_VERSION)
    root = job.store / "zarr.json"
    if damage == "torn root":
        root.write_bytes(root.read_bytes()[:40])
    elif damage == "no status array":
        shutil.rmtree(job.store / "status")
    elif damage == "torn status metadata":
        status = job.store / "status" / "zarr.json"
        status.write_bytes(status.read_bytes()[:30])
    elif damage == "no theta2 array":
        shutil.rmtree(job.store / "theta2")
    else:
        shutil.copy(job.store / "status" / "zarr.json", root)
    before = {p: p.read_bytes() for p in job.store.rglob("*") if p.is_file()}
    capsys.readouterr()
    for argv in (["run", str(config)], ["status", str(job.store)], ["resume", str(job.store)]):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err, (argv, err)
    assert {p: p.read_bytes() for p in job.store.rglob("*") if p.is_file()} == before


def _hold_lock(path: Path, seconds: float, ready: Path) -> subprocess.Popen[bytes]:
    code = (
        "import sys, time\n"
        "from pathlib import Path\n"
        "from pipeline.store import lock_store\n"
        "with lock_store(Path(sys.argv[1]), wait_s=0):\n"
        "    Path(sys.argv[3]).touch()\n"
        "    time.sleep(float(sys.argv[2]))\n"
    )
    return subprocess.Popen([sys.executable, "-c", code, str(path), str(seconds), str(ready)])


def test_a_driver_waits_out_a_brief_lock(write_config, tmp_path: Path) -> None:
    """`dpfractal status` holds the lock for an instant; a driver starting then still runs."""
    config = write_config(grid=GRID)
    job = load_job(config)
    ready = tmp_path / "locked"
    holder = _hold_lock(job.store, LOCK_WAIT_S / 4, ready)
    try:
        wait_for(ready.exists, 30, "the other process to take the lock")
        start = time.monotonic()
        with lock_store(job.store):
            waited = time.monotonic() - start
        assert 0 < waited < LOCK_WAIT_S
        holder.wait(timeout=30)
        assert main(["run", str(config)]) == 0
    finally:
        if holder.poll() is None:
            os.kill(holder.pid, signal.SIGKILL)
        holder.wait()


def test_a_driver_still_refuses_a_held_lock(
    write_config, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = write_config(grid=GRID)
    job = load_job(config)
    ready = tmp_path / "locked"
    holder = _hold_lock(job.store, 60, ready)
    try:
        wait_for(ready.exists, 30, "the other process to take the lock")
        start = time.monotonic()
        assert main(["run", str(config)]) == 2
        assert time.monotonic() - start >= LOCK_WAIT_S
    finally:
        os.kill(holder.pid, signal.SIGKILL)
        holder.wait()
    assert "in use by another dpfractal driver" in capsys.readouterr().err
    assert not (job.store / "zarr.json").exists()
