"""Every failure is one clear line with its exit status, never a traceback, and a run stopped
by a signal, a full disk or a read-only folder resumes to the same bytes.

Real parts: the `dpfractal` console script as a process group, tmpfs mounts that fill up or
are read-only (skipped, with the reason, where this machine cannot mount one).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from conftest import chunk_bytes, store_arrays, wait_for

from pipeline.cli import main
from pipeline.cli.app import shorten
from pipeline.config import load_job

DPFRACTAL = Path(sys.executable).with_name("dpfractal")


@pytest.fixture
def tmpfs(tmp_path: Path) -> Iterator[Callable[..., Path]]:
    """mount(name, size, *options): a fresh tmpfs under tmp_path, unmounted afterwards."""
    mounted: list[Path] = []

    def mount(name: str, size: str, *options: str) -> Path:
        path = tmp_path / name
        path.mkdir()
        command = ["mount", "-t", "tmpfs", "-o", ",".join([f"size={size}", *options])]
        result = subprocess.run([*command, "tmpfs", str(path)], capture_output=True, text=True)
        if result.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here: {result.stderr.strip() or result.returncode}")
        mounted.append(path)
        return path

    yield mount
    for path in reversed(mounted):
        subprocess.run(["umount", "-l", str(path)], check=False)


def _one_line(err: str) -> str:
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


def test_long_words_are_shortened() -> None:
    line = shorten("cannot write /" + "x" * 5_000_000 + " now")
    assert len(line) < 300 and line.startswith("cannot write /xxx") and line.endswith("xx now")
    assert "(5,000,001 characters)" in line
    assert shorten("a normal line") == "a normal line"


def test_a_config_that_is_too_large_is_one_line(tmp_path: Path, capsys) -> None:
    config = tmp_path / "big.yaml"
    config.write_text("physics: {model: point}\n" + "# padding\n" * 200_000)
    assert main(["run", str(config)]) == 2
    assert "too large for a job config" in _one_line(capsys.readouterr().err)


def test_a_store_that_is_a_file_is_refused_before_any_cluster(
    write_config, tmp_path: Path, capsys
) -> None:
    config = write_config(cluster={"workers": 2})
    (tmp_path / "a-file").write_text("not a store")
    assert main(["run", str(config), "--store", str(tmp_path / "a-file")]) == 2
    captured = capsys.readouterr()
    assert _one_line(captured.err) == f"error: {tmp_path / 'a-file'} is a file, not a store folder"
    assert "local cluster" not in captured.out


def test_a_changed_config_is_refused_before_the_cluster_starts(write_config, capsys) -> None:
    assert main(["run", str(write_config())]) == 0
    changed = write_config(flip={"t_max": 4.0}, cluster={"workers": 2})
    capsys.readouterr()
    assert main(["run", str(changed)]) == 2
    captured = capsys.readouterr()
    assert "holds a different job" in captured.err and "Traceback" not in captured.err
    assert "local cluster" not in captured.out


def test_a_five_megabyte_store_path_is_one_short_line(write_config, tmp_path: Path, capsys) -> None:
    store = tmp_path / ("x" * 5_000_000)
    assert main(["run", str(write_config()), "--store", str(store)]) == 1
    line = _one_line(capsys.readouterr().err)
    assert len(line) < 400 and "File name too long" in line


def test_a_full_disk_at_creation_and_mid_run_resumes_to_the_same_bytes(
    write_config, tmpfs, capsys
) -> None:
    grid = {"resolution": [64, 64], "tile": 8}
    reference = load_job(write_config("reference", grid=grid))
    assert main(["run", str(write_config("reference", grid=grid))]) == 0
    small = tmpfs("small", "8k")
    config = write_config(grid=grid, store=str(small / "map.zarr"))
    capsys.readouterr()
    assert main(["run", str(config)]) == 1  # full while the store is created
    assert "No space left on device" in _one_line(capsys.readouterr().err)
    subprocess.run(["mount", "-o", "remount,size=400k", str(small)], check=True)
    assert main(["run", str(config)]) == 1  # created, then full between tiles
    line = _one_line(capsys.readouterr().err)
    assert "No space left on device" in line and "finished tiles are kept" in line
    _, status = store_arrays(small / "map.zarr")
    assert status.any() and not status.all()  # some tiles landed before the disk filled
    subprocess.run(["mount", "-o", "remount,size=8m", str(small)], check=True)
    assert main(["resume", str(small / "map.zarr")]) == 0
    assert chunk_bytes(small / "map.zarr") == chunk_bytes(reference.store)


def test_render_into_a_read_only_folder_is_one_line(write_config, tmpfs, capsys) -> None:
    config = write_config()
    assert main(["run", str(config)]) == 0
    read_only = tmpfs("read-only", "1m", "ro")
    capsys.readouterr()
    store = load_job(config).store
    assert main(["render", str(store), "--out", str(read_only / "renders")]) == 1
    assert "Read-only file system" in _one_line(capsys.readouterr().err)


def _driver(*args: str) -> subprocess.Popen[str]:
    # The console script, as a terminal starts it: its own process group, workers included.
    return subprocess.Popen(
        [str(DPFRACTAL), *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def _group_gone(group: int) -> bool:
    try:
        os.killpg(group, 0)
    except ProcessLookupError:
        return True
    return False


def _tiles(store: Path) -> int:
    return sum(1 for chunk in (store / "status" / "c").rglob("*") if chunk.is_file())


def _stop(driver: subprocess.Popen[str], store: Path, number: int, group: bool) -> str:
    """Send the signal once the driver has written a tile, and return its stderr."""
    before = _tiles(store) if (store / "status" / "c").exists() else 0
    wait_for(lambda: (store / "status" / "c").exists() and _tiles(store) > before, 120, "a tile")
    (os.killpg if group else os.kill)(driver.pid, number)
    _, err = driver.communicate(timeout=120)
    assert driver.returncode == 128 + number, err
    wait_for(lambda: _group_gone(driver.pid), 30, "every process of the driver's group to end")
    return err


def test_ctrl_c_and_sigterm_stop_a_run_in_one_line_and_it_resumes(write_config) -> None:
    # 64 tiles of 64 cells, those that never flip run 200 s: each tile takes long enough that
    # a signal sent after the first lands mid-run, and the whole job stays a few seconds.
    grid = {"resolution": [64, 64], "tile": 8}
    flip = {"t_max": 200.0}
    reference = write_config("reference", grid=grid, flip=flip)
    assert main(["run", str(reference)]) == 0
    config = write_config(grid=grid, flip=flip, cluster={"workers": 2})
    store = load_job(config).store
    # Ctrl-C at a terminal: SIGINT to the whole process group, the workers included.
    err = _stop(_driver("run", str(config)), store, signal.SIGINT, group=True)
    assert err == f"error: interrupted; finished tiles are kept: dpfractal resume {store}\n"
    # SIGTERM to the driver alone (a batch system stopping the job): the same, status 143.
    err = _stop(_driver("resume", str(store)), store, signal.SIGTERM, group=False)
    assert err == f"error: terminated; finished tiles are kept: dpfractal resume {store}\n"
    assert not store_arrays(store)[1].all(), "stop the runs mid-way"
    assert main(["resume", str(store), "--workers", "0"]) == 0  # in-process: no cluster start
    assert chunk_bytes(store) == chunk_bytes(load_job(reference).store)


def test_a_failed_task_is_our_line_alone_and_a_good_run_is_quiet(write_config) -> None:
    config = write_config(cluster={"workers": 1})
    run = subprocess.run([str(DPFRACTAL), "run", str(config)], capture_output=True, text=True)
    assert run.returncode == 0 and run.stderr == ""
    assert "dask dashboard: http://127.0.0.1:" in run.stdout  # the LocalCluster's, on loopback
    store = load_job(config).store
    for name in ("flip_time", "status"):
        for chunk in (store / name / "c").rglob("*"):
            if chunk.is_file():
                chunk.unlink()
    (store / "flip_time" / "c" / "0").rmdir()
    (store / "flip_time" / "c" / "0").write_text("a file where a folder belongs")
    run = subprocess.run([str(DPFRACTAL), "run", str(config)], capture_output=True, text=True)
    assert run.returncode == 1
    line = _one_line(run.stderr)
    assert line.startswith("error: task dpfractal-tile-") and "rerun to continue" in line


def test_a_malformed_scheduler_address_is_one_line(write_config, capsys) -> None:
    assert main(["run", str(write_config()), "--scheduler", "nonsense://x"]) == 1
    assert "cannot reach the scheduler at nonsense://x" in _one_line(capsys.readouterr().err)
