"""Sweeps: the sweep: section, one store of many maps, each slice equal to its standalone job."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import xarray as xr
from conftest import chunk_bytes, tiny_config, wait_for

from pipeline.cli import main
from pipeline.config import load_job
from pipeline.store import done_tiles
from pipeline.sweep_maps import map_jobs, map_label
from pipeline.sweep_settings import SweepRange
from pipeline.tiling import plan_tiles

# 32 x 24 cells in tiles of 8: symmetric, so mirror pairs are computed once.
GRID = {"resolution": [32, 24], "tile": 8}
MASSES = [0.5, 2.0]
ARRAYS = ("flip_time", "status", "horizon")


def _sweep(tmp_path: Path, name: str, sweep: dict[str, Any], **sections: Any) -> Path:
    import yaml

    config = tiny_config(f"{name}.zarr", grid=GRID, **sections) | {"sweep": sweep}
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    return path


def _standalone(write_config, name: str, **physics: float) -> Path:
    config = write_config(name, grid=GRID, physics=physics)
    assert main(["run", str(config)]) == 0
    return load_job(config).store


def _slice_chunks(store: Path, index: tuple[int, ...]) -> dict[str, bytes]:
    # The chunk files of one map of a sweep, keyed as a standalone store keys them.
    lead = "/".join(str(i) for i in index) + "/"
    files = {}
    for key, data in chunk_bytes(store).items():
        array, _, rest = key.partition("/c/")
        if array in ("mass2", "length2", "g", "mass", "length"):
            continue  # the sweep's own coordinates
        if rest.startswith(lead):
            files[f"{array}/c/{rest.removeprefix(lead)}"] = data
    return files


def test_a_range_gives_the_numbers_a_reader_types() -> None:
    log = SweepRange.model_validate({"from": 0.25, "to": 4, "count": 5, "spacing": "log"})
    assert log.values() == (0.25, 0.5, 1.0, 2.0, 4.0)
    linear = SweepRange.model_validate({"from": 0.5, "to": 2, "count": 4})
    assert linear.values() == (0.5, 1.0, 1.5, 2.0)


def test_each_map_is_the_standalone_job(tmp_path: Path) -> None:
    sweep = {"physics.mass2": MASSES, "physics.length2": {"from": 0.5, "to": 1, "count": 2}}
    job = load_job(tiny_config(tmp_path / "s.zarr") | {"sweep": sweep})
    maps = map_jobs(job)
    assert [index for index, _ in maps] == [(0, 0), (0, 1), (1, 0), (1, 1)]
    standalone = load_job(tiny_config(tmp_path / "s.zarr", physics={"mass2": 2.0, "length2": 0.5}))
    assert maps[2][1].result_hash() == standalone.result_hash()
    assert map_label(job, (1, 0)) == "mass2=2, length2=0.5"
    # The sweep is part of the result; a job without one keeps its hash and saved config.
    assert job.result_hash() != load_job(tiny_config(tmp_path / "s.zarr")).result_hash()
    assert "sweep" not in standalone.saved_config() and "sweep" not in standalone.result_spec()


def test_a_sweep_round_trips_through_its_saved_config(tmp_path: Path) -> None:
    sweep = {"physics.g": {"from": 1.62, "to": 9.81, "count": 3, "spacing": "log"}}
    job = load_job(tiny_config(tmp_path / "s.zarr") | {"sweep": sweep})
    again = load_job(job.saved_config())
    assert again.sweep == job.sweep and again.result_hash() == job.result_hash()


def test_the_sweep_sets_its_parameter_whatever_physics_says(tmp_path: Path) -> None:
    config = tiny_config(tmp_path / "s.zarr", physics={"g": 9.81}) | {
        "sweep": {"physics.g": [1.0, 2.0]}
    }
    job = load_job(config)
    assert [map_job.physics.g for _, map_job in map_jobs(job)] == [1.0, 2.0]
    assert "g" not in job.saved_config()["physics"] and "g" not in job.result_spec()["physics"]


def test_every_slice_equals_its_standalone_job_byte_for_byte(
    write_config, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = _sweep(tmp_path, "sweep", {"physics.mass2": MASSES})
    assert main(["run", str(config)]) == 0
    store = tmp_path / "sweep.zarr"
    maps = xr.open_zarr(store)
    assert maps.flip_time.dims == ("mass2", "theta2", "theta1")
    assert list(maps.mass2.values) == MASSES
    for index, mass2 in enumerate(MASSES):
        alone = _standalone(write_config, f"mass2-{mass2}", mass2=mass2)
        one = xr.open_zarr(alone)
        for name in ARRAYS:
            swept = maps[name].sel(mass2=mass2).values
            assert swept.tobytes() == one[name].values.tobytes(), (mass2, name)
        assert _slice_chunks(store, (index,)) == chunk_bytes(alone)
    # The maps differ: the island depends on the physics.
    assert not np.array_equal(maps.status.isel(mass2=0), maps.status.isel(mass2=1))
    capsys.readouterr()
    assert main(["status", str(store)]) == 0
    out = capsys.readouterr().out
    assert "maps: 2 / 2 complete" in out and "mass2=0.5: 12 / 12 tiles" in out


def test_a_two_dimensional_sweep_is_a_grid_of_standalone_maps(write_config, tmp_path: Path) -> None:
    sweep = {"physics.mass2": MASSES, "physics.length2": [0.5, 1.0]}
    config = _sweep(tmp_path, "grid", sweep)
    assert main(["run", str(config)]) == 0
    store = tmp_path / "grid.zarr"
    maps = xr.open_zarr(store)
    assert maps.flip_time.dims == ("mass2", "length2", "theta2", "theta1")
    alone = _standalone(write_config, "corner", mass2=2.0, length2=0.5)
    assert (
        maps.flip_time.sel(mass2=2.0, length2=0.5).values.tobytes()
        == xr.open_zarr(alone).flip_time.values.tobytes()
    )
    assert _slice_chunks(store, (1, 0)) == chunk_bytes(alone)


def test_a_sweep_too_big_for_the_disk_is_refused_with_nothing_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    big = {"resolution": [20000, 20000], "tile": 500}
    config = _sweep(tmp_path, "huge", {"physics.mass2": {"from": 0.1, "to": 10, "count": 1000}})
    text = config.read_text().replace("resolution:\n  - 32\n  - 24", "resolution: [20000, 20000]")
    config.write_text(text.replace("tile: 8", f"tile: {big['tile']}"))
    assert main(["run", str(config)]) == 2
    err = capsys.readouterr().err
    assert "sweep: 1000 maps of 20000 x 20000 cells need about" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "huge.zarr").exists()


def test_a_killed_sweep_resumes_to_identical_bytes(tmp_path: Path) -> None:
    grid = {"resolution": [64, 64], "tile": 16}
    sweep = {"physics.mass2": [0.5, 1.0, 2.0]}
    reference = _sweep(tmp_path, "reference", sweep, flip={"t_max": 8.0})
    reference.write_text(reference.read_text().replace("tile: 8", "tile: 16"))
    reference.write_text(reference.read_text().replace("- 32\n  - 24", "- 64\n  - 64"))
    assert main(["run", str(reference)]) == 0
    config = tmp_path / "killed.yaml"
    config.write_text(reference.read_text().replace("reference.zarr", "killed.zarr"))
    job = load_job(config)
    assert job.grid.resolution == (grid["resolution"][0], grid["resolution"][1])
    plan = plan_tiles(job.grid)
    code = "import sys; from pipeline.cli import main; sys.exit(main(sys.argv[1:]))"
    driver = subprocess.Popen(
        [sys.executable, "-c", code, "run", str(config), "--workers", "0"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    done_now = lambda: sum(len(done_tiles(job.store, plan, (i,))) for i in range(3))  # noqa: E731
    try:
        # A tile is done once its status chunk is in place (the folder comes before the file).
        wait_for(lambda: done_now() > 0, 60, "the first tile")
    finally:
        os.kill(driver.pid, signal.SIGKILL)
        driver.wait()
    done = done_now()
    assert 0 < done < 3 * len(plan), "kill the driver mid-sweep"
    assert main(["status", str(job.store)]) == 0
    assert main(["resume", str(job.store)]) == 0
    assert chunk_bytes(job.store) == chunk_bytes(tmp_path / "reference.zarr")


def test_verify_finds_and_repair_recomputes_a_damaged_map_tile(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = _sweep(tmp_path, "sweep", {"physics.mass2": MASSES})
    assert main(["run", str(config)]) == 0
    store = tmp_path / "sweep.zarr"
    before = chunk_bytes(store)
    assert main(["verify", str(store), "--recompute", "1"]) == 0
    out = capsys.readouterr().out
    assert "24 intact, 0 pending" in out and "24 recomputed: all bit-identical" in out
    # One chunk of the second map (mass2 = 2) damaged, as a bit flip or a torn write leaves it.
    damaged = store / "flip_time" / "c" / "1" / "1" / "2"
    damaged.write_bytes(damaged.read_bytes()[:-3] + b"xyz")
    assert main(["verify", str(store)]) == 3
    out = capsys.readouterr().out
    assert "damaged map (1,), tile (row 1, col 2" in out and "23 intact" in out
    assert main(["resume", str(store), "--repair"]) == 0
    assert chunk_bytes(store) == before
    assert main(["verify", str(store)]) == 0


def test_extend_and_submit_refuse_a_sweep(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = _sweep(tmp_path, "sweep", {"physics.mass2": MASSES})
    assert main(["run", str(config)]) == 0
    capsys.readouterr()
    assert main(["extend", str(tmp_path / "sweep.zarr"), "--t-max", "5"]) == 2
    assert "holds a sweep, which extend cannot yet take on" in capsys.readouterr().err
    assert main(["submit", str(config), "--scheduler", "tcp://127.0.0.1:1"]) == 2
    assert "is a sweep" in capsys.readouterr().err


@pytest.mark.parametrize(
    "metrics", [["flip_time", "lyapunov", "megno", "flips"], ["flip_time", "certainty"]]
)
def test_chaos_and_certainty_slices_equal_their_standalone_jobs(
    metrics: list[str], write_config, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = _sweep(tmp_path, "sweep", {"physics.mass2": MASSES}, metrics=metrics)
    assert main(["run", str(config)]) == 0
    store = tmp_path / "sweep.zarr"
    alone = write_config("alone", grid=GRID, physics={"mass2": 2.0}, metrics=metrics)
    assert main(["run", str(alone)]) == 0
    assert _slice_chunks(store, (1,)) == chunk_bytes(load_job(alone).store)
    assert main(["verify", str(store)]) == 0
    if "megno" in metrics:
        capsys.readouterr()
        assert main(["sweep-summary", str(store), "--plot", str(tmp_path / "s.png")]) == 0
        rows = [line for line in capsys.readouterr().out.splitlines() if "mass2=" in line]
        assert len(rows) == 2 and all(row.split()[-1].endswith("%") for row in rows)
