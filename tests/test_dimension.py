"""`dpfractal dimension`: f(eps) on the cluster, box counting and basin entropy of a store."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import zarr
from conftest import DaskCluster, tiny_config
from PIL import Image

import kernels
from pipeline.cli import main
from pipeline.cli.dimension import outcome_bands
from pipeline.compute import run_job, uncertain_starts
from pipeline.config import load_job
from pipeline.experiments import uncertainty_starts

ZOOMS = {"bud": {"theta1": [1.1, 2.2], "theta2": [0.8, 1.7]}}
ARGS = ["--samples", "300", "--steps", "4", "--eps-min", "1e-3"]


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("dimension")
    config = tiny_config(folder / "map.zarr", flip={"t_max": 8.0}, zooms=ZOOMS)
    config["grid"] |= {"resolution": [64, 64], "tile": 32}
    job = load_job(config)
    run_job(job)
    return job.store


def test_uncertain_starts_are_the_kernels_verdicts(store: Path) -> None:
    from pipeline.store import saved_job

    job = saved_job(store)
    eps = np.array([0.1, 0.01])
    starts = uncertainty_starts(((-3.0, 3.0), (-3.0, 3.0)), eps, 2500, 7)
    table = uncertain_starts(job, starts)  # two batches, in this process
    theta1, theta2, moved1, moved2 = starts
    flips = np.isfinite(kernels.flip_times(theta1, theta2, **job.kernel_kwargs()))
    for k in range(eps.size):
        moved = kernels.flip_times(moved1[:, k], moved2[:, k], **job.kernel_kwargs())
        np.testing.assert_array_equal(table[:, k], np.isfinite(moved) != flips)
    assert table[:, 0].sum() > table[:, 1].sum() > 0  # fewer uncertain starts at smaller eps


def test_dimension_on_a_cluster_prints_every_measure_and_writes_the_plot(
    store: Path, tmp_path: Path, dask_cluster: DaskCluster, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "figures"
    assert main(["dimension", str(store), *ARGS, "--scheduler", dask_cluster.address,
                 "--out", str(out)]) == 0  # fmt: skip
    text = capsys.readouterr().out
    for expected in ("D_box = ", "S_bb = ", "power law f ~ ε^α", "f₀ = ", "f₀ > 0 at 3 σ"):
        assert expected in text, text
    with Image.open(out / "map-dimension.png") as image:
        assert image.format == "PNG"
    summary = json.loads((out / "map-dimension.json").read_text())
    assert summary["samples"] == 300 and len(summary["fractions"]) == 4
    assert summary["fractions"][0] >= summary["fractions"][-1]
    assert 0.5 < summary["box_dimension"] < 2.1
    # The same starts in this process give the same fractions (the seed fixes them).
    assert main(["dimension", str(store), *ARGS, "--workers", "0", "--out", str(tmp_path)]) == 0
    again = json.loads((tmp_path / "map-dimension.json").read_text())
    assert again["fractions"] == summary["fractions"]


def test_a_window_is_measured_alone(store: Path, tmp_path: Path) -> None:
    assert main(["dimension", str(store), "--window", "bud", *ARGS, "--workers", "0",
                 "--out", str(tmp_path)]) == 0  # fmt: skip
    summary = json.loads((tmp_path / "map-dimension-bud.json").read_text())
    assert summary["window"] == "bud"


def test_bad_input_is_one_line_and_exit_2(
    store: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["dimension", str(store), "--window", "nowhere", "--workers", "0"]) == 2
    assert "no zoom 'nowhere' (it has: bud)" in capsys.readouterr().err
    assert main(["dimension", str(store), "--eps-min", "1", "--workers", "0"]) == 2
    assert "--eps-min/--eps-max" in capsys.readouterr().err
    partial = tmp_path / "partial.zarr"
    import shutil

    shutil.copytree(store, partial)
    status = zarr.open_array(partial, path="flip_time", mode="r+")
    status[:32, :32] = math.nan
    assert main(["dimension", str(partial), "--workers", "0"]) == 2
    err = capsys.readouterr().err
    assert "not computed yet" in err and len(err.strip().splitlines()) == 1


def test_outcome_bands_split_the_horizon() -> None:
    times = np.array([math.inf, 0.0, 4.9, 5.0, 24.99, 25.0])
    assert outcome_bands(times, 25.0).tolist() == [0, 1, 1, 2, 5, 5]
