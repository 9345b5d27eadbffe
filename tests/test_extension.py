"""Extending a finished map to a later t_max: the same bytes as a fresh run, however it stops."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import zarr
from conftest import DaskCluster, chunk_bytes, wait_for

import kernels
from pipeline.cli import main
from pipeline.compute import extension
from pipeline.config import load_job
from pipeline.metrics import HORIZON, STATUS_FLIPPED, STATUS_NO_FLIP
from pipeline.pictures import open_map
from pipeline.store.horizons import tile_horizons
from pipeline.tiling import plan_tiles

# Symmetric about 0 (mirror pairs) and holding the energy island.
GRID = {"resolution": [32, 32], "tile": 8}


def _all_bytes(store: Path) -> dict[str, bytes]:
    return {
        str(f.relative_to(store)): f.read_bytes() for f in sorted(store.rglob("*")) if f.is_file()
    }


def _map(store: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    view = open_map(store)
    return (
        np.asarray(view["flip_time"]),
        np.asarray(view["status"]),
        np.asarray(zarr.open_array(store, path=HORIZON, mode="r")[:]),
    )


@pytest.fixture(scope="module")
def fresh_50(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One run from rest to 50 s: what every extension to 50 s must equal."""
    import yaml
    from conftest import tiny_config

    folder = tmp_path_factory.mktemp("fresh")
    config = folder / "fresh.yaml"
    config.write_text(yaml.safe_dump(tiny_config("fresh.zarr", grid=GRID, flip={"t_max": 50.0})))
    assert main(["run", str(config)]) == 0
    return folder / "fresh.zarr"


def test_a_ladder_of_extensions_equals_a_fresh_run_byte_for_byte(
    write_config, fresh_50: Path, dask_cluster: DaskCluster, capsys: pytest.CaptureFixture[str]
) -> None:
    job = load_job(write_config(grid=GRID, flip={"t_max": 10.0}))
    assert main(["run", str(write_config(grid=GRID, flip={"t_max": 10.0}))]) == 0
    assert main(["extend", str(job.store), "--t-max", "25"]) == 0
    # The last rung on real dask workers, from a config that differs only in t_max.
    longer = write_config(grid=GRID, flip={"t_max": 50.0})
    assert main(["extend", str(longer), "--scheduler", dask_cluster.address]) == 0
    assert chunk_bytes(job.store) == chunk_bytes(fresh_50)
    attributes = zarr.open_group(job.store, mode="r").attrs
    assert [rung["t_max"] for rung in attributes["horizons"]] == [10.0, 25.0, 50.0]
    assert all("finished" in rung for rung in attributes["horizons"][1:])
    assert attributes["extending"] is None
    assert attributes["result_hash"] == zarr.open_group(fresh_50, mode="r").attrs["result_hash"]
    assert main(["verify", str(job.store), "--recompute", "1"]) == 0
    # Mirror pairs were continued once: the saved states of the two halves are mirror images.
    state = np.asarray(zarr.open_array(job.store, path="continuation/state", mode="r")[:])
    theta1 = state[..., kernels.STATE_FIELDS.index("theta1")]
    swinging = np.isfinite(theta1)
    assert swinging.any() and np.array_equal(swinging, swinging[::-1, ::-1])
    np.testing.assert_array_equal(theta1[swinging], -theta1[::-1, ::-1][swinging])


def test_extension_works_only_the_cells_still_swinging(write_config, capsys) -> None:
    job = load_job(write_config(grid=GRID, flip={"t_max": 10.0}))
    assert main(["run", str(write_config(grid=GRID, flip={"t_max": 10.0}))]) == 0
    swinging = int((_map(job.store)[1] == STATUS_NO_FLIP).sum())
    capsys.readouterr()
    assert main(["extend", str(job.store), "--t-max", "20"]) == 0
    out = capsys.readouterr().out
    # The progress and the report count the cells integrated, not the cells of the map: those
    # still swinging, one of each mirror pair.
    assert 0 < swinging < job.grid.resolution[0] ** 2 / 4
    assert f"{swinging // 2}/{swinging // 2} cells" in out and f"{swinging // 2:,} points" in out


@pytest.mark.parametrize(
    ("task", "arrays", "mirror_too"),
    [(0, 1, True), (0, 2, True), (2, 3, True), (5, 4, True), (0, 0, False), (1, 1, False),
     (3, 2, False), (4, 3, False)],
)  # fmt: skip
def test_an_extension_stopped_at_any_write_reads_consistently_and_resumes_to_the_same_bytes(
    write_config,
    fresh_50: Path,
    monkeypatch: pytest.MonkeyPatch,
    task: int,
    arrays: int,
    mirror_too: bool,
) -> None:
    """Stop the driver after `task` whole tiles and `arrays` arrays of the next one; without
    `mirror_too`, after the next array's write to that tile too, before the write to its mirror
    (a SIGKILL between the two once left the mirror stale for good: its tile read as done)."""
    config = write_config(grid=GRID, flip={"t_max": 25.0})
    job = load_job(config)
    assert main(["run", str(config)]) == 0
    before = _map(job.store)
    written = []
    real_write = extension.write_tile

    def write_then_stop(location, tile, values, specs, mirror=None):
        if len(written) == task:
            if mirror_too:
                real_write(location, tile, values, specs[:arrays], mirror)
            else:  # `specs` holds only the arrays that change, the horizon always
                whole = min(arrays, len(specs) - 1)
                real_write(location, tile, values, specs[:whole], mirror)
                real_write(location, tile, values, specs[whole : whole + 1], None)
            raise SystemExit("killed")  # not an Exception: nothing catches it on the way out
        real_write(location, tile, values, specs, mirror)
        written.append(tile)

    monkeypatch.setattr(extension, "write_tile", write_then_stop)
    with pytest.raises(SystemExit):
        main(["extend", str(job.store), "--t-max", "50"])
    monkeypatch.undo()
    # Every cell reads at the horizon it is labelled with: the 25 s map or the 50 s one.
    flip_time, status, horizon = _map(job.store)
    after = _map(fresh_50)
    for labelled, reference in ((25.0, before), (50.0, after)):
        cells = horizon == labelled
        np.testing.assert_array_equal(flip_time[cells], reference[0][cells])
        np.testing.assert_array_equal(status[cells], reference[1][cells])
    assert (horizon == 25.0).any()
    assert np.isin(horizon, (25.0, 50.0)).all()
    assert main(["resume", str(job.store)]) == 0
    assert chunk_bytes(job.store) == chunk_bytes(fresh_50)


def test_a_driver_killed_by_sigkill_mid_extension_resumes_to_the_same_bytes(
    write_config, tmp_path: Path
) -> None:
    grid = {"resolution": [128, 128], "tile": 8}
    reference = write_config("reference", grid=grid, flip={"t_max": 40.0})
    assert main(["run", str(reference)]) == 0
    config = write_config("killed", grid=grid, flip={"t_max": 10.0})
    job = load_job(config)
    assert main(["run", str(config)]) == 0
    plan = plan_tiles(job.grid)
    code = "import sys; from pipeline.cli import main; sys.exit(main(sys.argv[1:]))"
    driver = subprocess.Popen(
        [sys.executable, "-c", code, "extend", str(job.store), "--t-max", "40", "--workers", "0"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    moved = lambda: sum(h == 40.0 for h in tile_horizons(job.store, plan).values())  # noqa: E731
    try:
        wait_for(lambda: moved() > 0, 120, "the first tile extended")
    finally:
        os.kill(driver.pid, signal.SIGKILL)
        driver.wait()
    assert 0 < moved() < len(plan), "kill the driver mid-extension"
    assert main(["resume", str(job.store)]) == 0
    assert chunk_bytes(job.store) == chunk_bytes(tmp_path / "reference.zarr")


def test_a_shorter_horizon_is_a_view_of_the_map(write_config, tmp_path: Path) -> None:
    short = load_job(write_config("short", grid=GRID, flip={"t_max": 12.0}))
    long = load_job(write_config("long", grid=GRID, flip={"t_max": 30.0}))
    for job in (short, long):
        assert main(["run", str(tmp_path / f"{Path(job.store).stem}.yaml")]) == 0
    for job in (short, long):
        out = tmp_path / Path(job.store).stem
        args = ["render", str(job.store), "--size", "16", "--no-native", "--out", str(out)]
        assert main([*args, "--t-max", "12"]) == 0
    image = "-log-16x16.png"
    assert (tmp_path / "short" / f"short{image}").read_bytes() == (
        tmp_path / "long" / f"long{image}"
    ).read_bytes()
    assert main(["render", str(short.store), "--t-max", "13"]) == 2  # longer: extend it


def _refused(
    args: list[str], store: Path, capsys: pytest.CaptureFixture[str], says: str, lines: int = 1
) -> None:
    before = _all_bytes(store)
    capsys.readouterr()
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and len(err.strip().splitlines()) == lines, err
    assert says in err, err
    assert _all_bytes(store) == before  # untouched


def test_bad_extensions_are_one_line_exit_2_and_leave_the_store_untouched(
    write_config, capsys: pytest.CaptureFixture[str]
) -> None:
    config = write_config(grid=GRID, flip={"t_max": 10.0})
    store = Path(load_job(config).store)
    assert main(["run", str(config)]) == 0
    _refused(["extend", str(store), "--t-max", "10"], store, capsys, "already holds t_max 10.0 s")
    _refused(["extend", str(store), "--t-max", "4"], store, capsys, "--t-max 4.0")
    _refused(["extend", str(store)], store, capsys, "--t-max SECONDS")
    other = write_config(grid=GRID, flip={"t_max": 20.0}, physics={"mass2": 2.0})
    _refused(["extend", str(other)], store, capsys, "physics.mass2 differ")
    # A map made before kernels saved their states.
    meta = json.loads((store / "zarr.json").read_text())
    meta["attributes"]["kernel_version"] = "1.2.0"
    (store / "zarr.json").write_text(json.dumps(meta))
    _refused(["extend", str(store), "--t-max", "20"], store, capsys, "saved no states")
    meta["attributes"]["kernel_version"] = kernels.KERNEL_VERSION
    (store / "zarr.json").write_text(json.dumps(meta))
    # An incomplete map: resume it first.
    (store / "status" / "c" / "0" / "0").unlink()
    _refused(["extend", str(store), "--t-max", "20"], store, capsys, "is incomplete")


def test_an_extension_under_way_is_finished_before_another(
    write_config, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    config = write_config(grid=GRID, flip={"t_max": 10.0})
    store = Path(load_job(config).store)
    assert main(["run", str(config)]) == 0

    def stop(*args, **kwargs):
        raise SystemExit("killed")

    monkeypatch.setattr(extension, "write_tile", stop)
    with pytest.raises(SystemExit):
        main(["extend", str(store), "--t-max", "20"])
    monkeypatch.undo()
    _refused(["extend", str(store), "--t-max", "30"], store, capsys, "being extended to 20.0 s")
    assert main(["extend", str(store), "--t-max", "20"]) == 0  # the same one goes on
    flip_time, status, horizon = _map(store)
    assert (horizon == 20.0).all() and (status == STATUS_FLIPPED).any()
    assert np.nanmax(np.where(np.isfinite(flip_time), flip_time, np.nan)) <= 20.0


def test_an_extension_on_object_storage_equals_a_fresh_local_run(
    s3, write_config, fresh_50: Path
) -> None:
    url = s3.url("extended.zarr")
    config = write_config(grid=GRID, flip={"t_max": 25.0}, store=url)
    assert main(["run", str(config)]) == 0
    assert main(["extend", url, "--t-max", "50"]) == 0
    assert s3.chunk_bytes("extended.zarr") == chunk_bytes(fresh_50)


def test_the_commands_around_an_extension_say_what_to_do(
    write_config, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    config = write_config(grid=GRID, flip={"t_max": 10.0})
    store = Path(load_job(config).store)
    assert main(["run", str(config)]) == 0
    # `run` of the same job at a longer t_max points at `extend`.
    capsys.readouterr()
    assert main(["run", str(write_config(grid=GRID, flip={"t_max": 30.0}))]) == 2
    assert f"dpfractal extend {store} --t-max 30" in capsys.readouterr().err
    monkeypatch.setattr(extension, "write_tile", lambda *args, **kwargs: sys.exit("killed"))
    with pytest.raises(SystemExit):
        main(["extend", str(store), "--t-max", "20"])
    monkeypatch.undo()
    capsys.readouterr()
    assert main(["status", str(store)]) == 0
    assert "horizon: 10 s -> 20 s; extending to 20 s: 0 / 16 tiles there" in capsys.readouterr().out
    # Verify would call tiles at either horizon damaged: it asks for the extension to finish.
    assert main(["verify", str(store)]) == 2
    assert f"`dpfractal resume {store}` finishes that first" in capsys.readouterr().err
    assert main(["resume", str(store)]) == 0
    capsys.readouterr()
    assert main(["status", str(store)]) == 0
    out = capsys.readouterr().out
    assert "horizon: 10 s -> 20 s\n" in out and "state: complete" in out
    assert main(["verify", str(store)]) == 0


def test_evolution_horizons_span_the_ladder_in_log_time(write_config) -> None:
    from pipeline.pictures import evolution_horizons, open_map, read_map_info

    config = write_config(grid=GRID, flip={"t_max": 10.0})
    assert main(["run", str(config)]) == 0
    store = load_job(config).store
    assert main(["extend", str(store), "--t-max", "1000"]) == 0
    info = read_map_info(open_map(store))
    horizons = evolution_horizons(info, 5, "log", first=10.0)
    np.testing.assert_allclose(horizons, [10.0, 10**1.5, 100.0, 10**2.5, 1000.0])
    assert evolution_horizons(info, 4) == [250.0, 500.0, 750.0, 1000.0]
    with pytest.raises(ValueError, match="linear or log"):
        evolution_horizons(info, 4, "cubic")
    assert main(["evolution", str(store), "--spacing", "log", "--frames", "3", "--size", "32"]) == 0


def test_a_map_of_the_previous_kernel_still_reads_and_says_it_must_be_recomputed(
    write_config, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import shutil

    config = write_config(grid=GRID, flip={"t_max": 10.0})
    store = Path(load_job(config).store)
    assert main(["run", str(config)]) == 0
    # What kernel 1.2.0 wrote: format 2, no horizon, no saved states.
    shutil.rmtree(store / "continuation")
    shutil.rmtree(store / "horizon")
    meta = json.loads((store / "zarr.json").read_text())
    consolidated = meta["consolidated_metadata"]["metadata"]
    for name in [name for name in consolidated if name.startswith(("continuation", "horizon"))]:
        del consolidated[name]
    meta["attributes"] |= {"dpfractal_store_format": 2, "kernel_version": "1.2.0"}
    del meta["attributes"]["horizons"]
    (store / "zarr.json").write_text(json.dumps(meta))
    for args in (["status"], ["verify"], ["render", "--size", "16", "--out", str(tmp_path)]):
        assert main([args[0], str(store), *args[1:]]) == 0, args
    _refused(["extend", str(store), "--t-max", "20"], store, capsys, "saved no states")
    # The listing of what differs, as for any other job's store.
    _refused(["resume", str(store)], store, capsys, "kernel_version: store has '1.2.0'", lines=3)
