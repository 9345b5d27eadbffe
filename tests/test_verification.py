"""`dpfractal verify`: every kind of damage to a finished store is found, named and repaired."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import zarr
from conftest import DaskCluster, chunk_bytes, store_arrays

from pipeline.cli import main
from pipeline.compute import check_tile, verify_job
from pipeline.config import load_job
from pipeline.store import saved_job
from pipeline.store import store_arrays as layout_arrays
from pipeline.store.layout import COORDINATES, is_checksummed
from pipeline.tiling import plan_tiles

GRID = {"resolution": [32, 24], "tile": 8}


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished store, never touched: what every repaired store must equal."""
    from conftest import tiny_config

    job = load_job(tiny_config(tmp_path_factory.mktemp("reference") / "map.zarr", grid=GRID))
    assert main(["run", str(_write(job))]) == 0
    return job.store


def _write(job) -> Path:
    import yaml

    config = job.store.with_suffix(".yaml")
    config.write_text(yaml.safe_dump(job.model_dump(mode="json") | {"store": job.store.name}))
    return config


@pytest.fixture
def store(reference: Path, tmp_path: Path) -> Path:
    copy = tmp_path / "map.zarr"
    shutil.copytree(reference, copy)
    return copy


def _chunk(store: Path, array: str, row: int, col: int) -> Path:
    return store / array / "c" / str(row) / str(col)


def _flip_bit(path: Path, bit: int) -> None:
    data = bytearray(path.read_bytes())
    data[bit // 8] ^= 1 << (bit % 8)
    path.write_bytes(bytes(data))


def _damage(store: Path, kind: str) -> str:
    """Damage tile (1, 2) of flip_time one way; returns what verify must say about it."""
    chunk = _chunk(store, "flip_time", 1, 2)
    if kind == "truncate":
        chunk.write_bytes(chunk.read_bytes()[: len(chunk.read_bytes()) // 2])
        return "flip_time cannot be read"
    if kind == "delete":
        chunk.unlink()
        return "64 finished cells holding no data (NaN: a lost chunk?)"
    if kind == "flip a bit":
        _flip_bit(chunk, 4 * chunk.stat().st_size + 5)  # a bit in the middle
        return "flip_time cannot be read"
    if kind == "garbage":
        chunk.write_bytes(b"\x00garbage" * 20)
        return "flip_time cannot be read"
    raise ValueError(kind)


def test_every_array_of_a_new_store_is_checksummed(reference: Path) -> None:
    job = saved_job(reference)
    for name in (*(spec.name for spec in layout_arrays(job)), *COORDINATES):
        assert is_checksummed(zarr.open_array(reference, path=name, mode="r")), name


@pytest.mark.parametrize("kind", ["truncate", "delete", "flip a bit", "garbage"])
def test_damage_is_found_named_and_repaired(
    kind: str, store: Path, reference: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    said = _damage(store, kind)
    capsys.readouterr()
    assert main(["verify", str(store)]) == 3
    captured = capsys.readouterr()
    assert "1 damaged" in captured.out
    assert f"damaged tile (row 1, col 2; cells 8:16 x 16:24): {said}" in captured.out
    assert captured.err.strip() == (
        f"error: {store}: 1 damaged tiles or coordinates; "
        f"`dpfractal verify {store} --repair` recomputes them"
    )
    assert main(["verify", str(store), "--repair"]) == 0
    assert "repaired 1 tiles" in capsys.readouterr().out
    assert chunk_bytes(store) == chunk_bytes(reference)


def test_every_bit_flip_in_a_chunk_is_caught(store: Path) -> None:
    job = saved_job(store)
    tile = plan_tiles(job.grid)[6]
    chunk = _chunk(store, "flip_time", 1, 2)
    original = chunk.read_bytes()
    offsets = np.linspace(0, len(original) * 8 - 1, 20).astype(int)
    for bit in offsets:
        _flip_bit(chunk, int(bit))
        assert check_tile(job, tile).state == "damaged", f"bit {bit} of {len(original) * 8}"
        chunk.write_bytes(original)
    assert check_tile(job, tile).state == "intact"


def test_values_that_contradict_each_other_are_damage(store: Path) -> None:
    # Written through zarr, so the checksums are right: only the cell-by-cell rules see it.
    job = saved_job(store)
    flip_time = zarr.open_array(store, path="flip_time", mode="r+")
    status = zarr.open_array(store, path="status", mode="r+")
    values, codes = np.asarray(flip_time[:]), np.asarray(status[:])
    flipped = np.argwhere(codes == 1)[0]
    island = np.argwhere(codes == 3)[0]
    flip_time[tuple(flipped)] = np.inf
    status[tuple(island)] = 2
    report = verify_job(job)
    problems = " ".join(problem for check in report.damaged for problem in check.problems)
    assert len(report.damaged) == 2
    assert "1 flipped cells without a flip time in [0, t_max]" in problems
    assert "1 island cells not marked 'cannot flip'" in problems
    assert values[tuple(island)] == np.inf


def test_recompute_finds_a_wrong_value_no_rule_can_see(store: Path) -> None:
    job = saved_job(store)
    flip_time = zarr.open_array(store, path="flip_time", mode="r+")
    codes = np.asarray(zarr.open_array(store, path="status", mode="r")[:])
    where = tuple(np.argwhere(codes == 1)[0])
    flip_time[where] = np.nextafter(np.float32(flip_time[where]), np.float32(np.inf))
    assert not verify_job(job).damaged  # a plausible flip time, one float32 ulp off
    report = verify_job(job, recompute=1.0, seed=1)
    assert report.recomputed == len(report.checks)
    (check,) = report.damaged
    assert check.problems == ("flip_time differs from a fresh computation",)


def test_a_lost_status_chunk_is_pending_and_resume_computes_it(
    store: Path, reference: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _chunk(store, "status", 0, 1).unlink()
    assert main(["verify", str(store)]) == 0
    assert "1 pending (not computed yet), 0 damaged" in capsys.readouterr().out
    assert main(["resume", str(store)]) == 0
    assert chunk_bytes(store) == chunk_bytes(reference)


def test_resume_repair_recomputes_damage_and_pending_tiles(
    store: Path, reference: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _damage(store, "flip a bit")
    _chunk(store, "status", 2, 3).unlink()
    assert main(["resume", str(store)]) == 0  # without --repair the damage stays
    assert main(["verify", str(store)]) == 3
    assert main(["resume", str(store), "--repair"]) == 0
    assert chunk_bytes(store) == chunk_bytes(reference)
    capsys.readouterr()
    assert main(["verify", str(store)]) == 0


def test_damaged_coordinates_are_found_and_rewritten(store: Path, reference: Path) -> None:
    theta1 = zarr.open_array(store, path="theta1", mode="r+")
    theta1[3] = theta1[3] + 1e-9
    assert main(["verify", str(store)]) == 3
    assert main(["verify", str(store), "--repair"]) == 0
    assert np.array_equal(
        zarr.open_array(store, path="theta1")[:], zarr.open_array(reference, path="theta1")[:]
    )


def test_broken_array_metadata_is_one_line(store: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (store / "flip_time" / "zarr.json").write_text("{not json")
    capsys.readouterr()
    assert main(["verify", str(store)]) == 2
    err = capsys.readouterr().err
    assert "is damaged: its flip_time array cannot be read" in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_status_says_whether_and_when_it_was_verified(
    store: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["status", str(store)]) == 0
    assert "verified: never (`dpfractal verify" in capsys.readouterr().out
    assert main(["verify", str(store)]) == 0
    capsys.readouterr()
    assert main(["status", str(store)]) == 0
    assert "12 tiles intact, 0 pending, 0 damaged" in capsys.readouterr().out
    _chunk(store, "status", 0, 0).unlink()
    assert main(["resume", str(store)]) == 0
    capsys.readouterr()
    assert main(["status", str(store)]) == 0
    assert "before the last tiles landed" in capsys.readouterr().out


def test_a_store_without_checksums_still_verifies_and_resumes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # The layout of format 1: zstd alone, as every store was made before checksums.
    from conftest import tiny_config
    from zarr.codecs import ZstdCodec

    from pipeline.store import layout

    monkeypatch.setattr(layout, "chunk_codecs", lambda: (ZstdCodec(level=0, checksum=False),))
    monkeypatch.setattr(layout, "FORMAT_VERSION", 1)
    job = load_job(tiny_config(tmp_path / "old.zarr", grid=GRID))
    config = _write(job)
    assert main(["run", str(config)]) == 0
    monkeypatch.undo()
    _chunk(job.store, "status", 1, 1).unlink()
    assert main(["resume", str(job.store)]) == 0
    assert store_arrays(job.store)[1].all()
    capsys.readouterr()
    assert main(["verify", str(job.store)]) == 0
    assert "chunks NOT checksummed" in capsys.readouterr().out


def test_render_of_a_damaged_store_is_one_line_exit_3(
    store: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _damage(store, "truncate")
    capsys.readouterr()
    assert main(["render", str(store), "--out", str(tmp_path / "renders")]) == 3
    err = capsys.readouterr().err
    assert err.startswith(f"error: {store}: a chunk cannot be read")
    assert "dpfractal verify" in err and len(err.strip().splitlines()) == 1


def test_verify_on_a_cluster_agrees(
    store: Path, dask_cluster: DaskCluster, capsys: pytest.CaptureFixture[str]
) -> None:
    _damage(store, "flip a bit")
    assert main(["verify", str(store), "--recompute", "0.5", "--seed", "3"]) == 3
    here = capsys.readouterr().out
    assert (
        main(
            [
                "verify",
                str(store),
                "--recompute",
                "0.5",
                "--seed",
                "3",
                "--scheduler",
                dask_cluster.address,
            ]
        )
        == 3
    )
    there = capsys.readouterr().out
    assert here.splitlines()[-3:] == there.splitlines()[-3:]
    assert "6 recomputed: all bit-identical" in there


def test_recompute_and_repair_refuse_a_store_of_another_kernel(
    store: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    zarr.open_group(store, mode="r+").update_attributes({"kernel_version": "0.9.0"})
    assert main(["verify", str(store)]) == 0  # the checks need no kernel
    capsys.readouterr()
    for option in ("--recompute=0.5", "--repair"):
        assert main(["verify", str(store), option]) == 2
        assert "kernel_version: store has '0.9.0'" in capsys.readouterr().err


def test_resume_repair_of_a_store_stopped_while_created_creates_it(
    write_config, tmp_path: Path
) -> None:
    import kernels
    from pipeline.store import creation_steps

    job = load_job(write_config(grid=GRID))
    job.store.mkdir()
    for step in creation_steps(job, kernels.KERNEL_VERSION)[:3]:
        step()
    assert main(["resume", str(job.store), "--repair"]) == 0
    assert store_arrays(job.store)[1].all()


def test_repair_waits_for_a_submitted_job_that_still_has_tasks(
    store: Path, reference: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # A scheduler without workers: the submitted task stays there, unfinished.
    cluster = DaskCluster(tmp_path)
    try:
        _chunk(store, "status", 0, 0).unlink()
        config = _write(saved_job(store))
        assert main(["submit", str(config), "--scheduler", cluster.address]) == 0
        capsys.readouterr()
        assert main(["status", str(store)]) == 0
        assert "running on the cluster: submitted to" in capsys.readouterr().out
        _damage(store, "flip a bit")
        assert main(["verify", str(store), "--repair"]) == 2
        assert "still has 1 tasks there; repair it once they are done" in capsys.readouterr().err
    finally:
        cluster.close()
    capsys.readouterr()
    assert main(["status", str(store)]) == 0
    assert "which does not answer" in capsys.readouterr().out
    assert main(["verify", str(store), "--repair"]) == 0
    assert main(["resume", str(store)]) == 0
    assert chunk_bytes(store) == chunk_bytes(reference)
