"""The chaos metrics through the pipeline: config, store layout, render --metric, and `buds`."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
import zarr
from conftest import chunk_bytes, tiny_config
from PIL import Image

import kernels
from pipeline.cli import main
from pipeline.compute.tasks import compute_tile
from pipeline.config import ConfigError, load_job
from pipeline.experiments import find_buds, measure_buds
from pipeline.metrics import REGULAR_MEGNO, job_metrics
from pipeline.tiling import plan_tiles, tile_centres

CHAOS = ["flip_time", "lyapunov", "megno", "flips"]


def test_a_default_job_keeps_its_hash_and_the_chaos_section_only_counts_when_used(
    tmp_path: Path,
) -> None:
    default = load_job(tiny_config(tmp_path / "s.zarr"))
    assert "chaos" not in default.result_spec()
    # The hash of the flip-time-only tiny job as before the chaos metrics existed, with kernel
    # 2.2.0's default tolerance for the second pendulum (4e-9; with 2.1.0's 2e-9 it was
    # 3a89dc5194b7b0f36144a13ab53f8daa670e5aff29b3022ec03c394a80dc27c0, with 2.0.0's 5e-10
    # 1db85ff5b65fd43e518ab1502458d032df70cad81574f383ead30d2573e9ab89, main 80cf4ca).
    assert default.result_hash() == (
        "403b8839096c30521989d1e761a8faa4de4b2bf11a205fb8fb010f6852297c59"
    )
    chaos = load_job(tiny_config(tmp_path / "s.zarr") | {"metrics": CHAOS})
    assert chaos.result_spec()["chaos"] == {
        "rtol": kernels.CHAOS_TOLERANCE,
        "atol": kernels.CHAOS_TOLERANCE,
        "renormalise": kernels.Pendulum().time_scale(),
    }
    tighter = load_job(
        tiny_config(tmp_path / "s.zarr") | {"metrics": CHAOS, "chaos": {"rtol": 1e-11}}
    )
    assert tighter.result_hash() != chaos.result_hash()
    with pytest.raises(ConfigError, match="chaos: settings for the lyapunov"):
        load_job(tiny_config(tmp_path / "s.zarr") | {"chaos": {"rtol": 1e-9}})


def test_one_integration_serves_all_three_metrics_of_a_tile(tmp_path: Path) -> None:
    job = load_job(tiny_config(tmp_path / "s.zarr") | {"metrics": CHAOS})
    tile = plan_tiles(job.grid)[5]
    values = compute_tile(job, tile, job_metrics(job))
    theta1, theta2 = tile_centres(job.grid, tile)
    lyap, megno, flips = kernels.chaos_indicators(
        theta1, theta2, **job.chaos.kernel_kwargs(job.physics.pendulum(), job.flip)
    )
    np.testing.assert_array_equal(values["lyapunov"].ravel(), lyap)
    np.testing.assert_array_equal(values["megno"].ravel(), megno)
    np.testing.assert_array_equal(values["flips"].ravel(), flips)


def test_a_chaos_store_opens_in_xarray_with_units_and_dimensions(
    write_config, tmp_path: Path
) -> None:
    plain = write_config("plain")
    assert main(["run", str(plain)]) == 0
    config = write_config("chaos", metrics=CHAOS)
    assert main(["run", str(config)]) == 0
    store = tmp_path / "chaos.zarr"
    data = xr.open_zarr(store)
    for name, units in (("lyapunov", "1/s"), ("megno", "1"), ("flips", None)):
        assert data[name].dims == ("theta2", "theta1")
        assert data[name].attrs.get("units") == units
        assert data[name].attrs["long_name"]
    assert data["flips"].dtype == np.int32 and int(data["flips"].min()) >= 0
    # The flip map beside them is the flip-time-only job's, byte for byte.
    plain_chunks, chaos_chunks = chunk_bytes(tmp_path / "plain.zarr"), chunk_bytes(store)
    assert plain_chunks == {key: chaos_chunks[key] for key in plain_chunks}
    flipped = data["status"].values == 1
    assert (data["flips"].values[flipped] > 0).mean() > 0.99
    assert np.isfinite(data["megno"].values).all()
    assert main(["verify", str(store)]) == 0
    # A flips chunk lost: verify names it.
    for chunk in (store / "flips" / "c").rglob("*"):
        if chunk.is_file():
            chunk.unlink()
            break
    assert main(["verify", str(store)]) == 3


def test_render_draws_each_metric_with_its_key(write_config, tmp_path: Path, capsys) -> None:
    zooms = {"bud": {"theta1": [1.0, 2.3], "theta2": [0.7, 1.8]}}
    config = write_config("chaos", metrics=CHAOS, zooms=zooms)
    assert main(["run", str(config)]) == 0
    store = tmp_path / "chaos.zarr"
    out = tmp_path / "renders"
    for metric in ("megno", "lyapunov", "flips"):
        assert main(["render", str(store), "--metric", metric, "--size", "16", "-o", str(out)]) == 0
        picture = np.asarray(Image.open(out / f"chaos-{metric}-16x16.png"))
        assert picture.shape == (16, 16, 3) and len(np.unique(picture.reshape(-1, 3), axis=0)) > 3
        assert (out / f"chaos-legend-{metric}.png").exists()
    native = np.asarray(Image.open(out / "chaos-megno-32x32.png")).astype(int)
    megno = zarr.open_group(store, mode="r")["megno"][:][::-1]  # image rows: high θ2 first
    # Regular cells (MEGNO below the threshold) are blue, chaotic ones red.
    regular, chaotic = megno < REGULAR_MEGNO - 0.5, megno > REGULAR_MEGNO + 3
    assert (native[regular][:, 2] > native[regular][:, 0]).mean() > 0.95
    assert (native[chaotic][:, 0] > native[chaotic][:, 2]).mean() > 0.95
    assert main(["render", str(store), "--zoom", "bud", "--metric", "megno", "-o", str(out)]) == 0
    assert list(out.glob("chaos-bud-megno-*.png"))
    capsys.readouterr()
    assert main(["render", str(store), "--metric", "entropy", "-o", str(out)]) == 2
    assert "--metric: expected one of flip_time, lyapunov, megno, flips" in capsys.readouterr().err
    plain = write_config("plain")
    assert main(["run", str(plain)]) == 0
    assert main(["render", str(tmp_path / "plain.zarr"), "--metric", "megno"]) == 2
    assert "the store holds no megno" in capsys.readouterr().err


def test_buds_are_no_flip_regions_reaching_away_from_the_island() -> None:
    status = np.ones((8, 10), dtype=np.uint8)
    status[1:4, 1:4] = 2  # a 9-cell region ...
    status[4, 1] = 2  # ... joined by an edge: 10 cells
    status[6, 8] = 2  # a lone late flipper
    status[5:8, 0:3] = 3  # the island is not a bud
    status[0, 6:9] = 2  # a region hugging the island's edge
    regions, dropped = find_buds(status, min_cells=3)
    assert [len(r) for r in regions] == [10, 3] and dropped == 1
    margin = np.full(status.shape, -20.0)  # J below the island's threshold (the sea: deep)
    margin[status == 3] = 1.0
    margin[1:5, 1:4] = -0.5
    margin[1, 3] = -8.0  # the bud reaches away from the island: 8 J of the map's 20
    margin[0, 6:9] = -1.0  # the edge region does not
    megno = np.where(status == 2, 1.0, 12.0)
    megno[1, 1] = 30.0
    report = measure_buds(
        status, megno, np.full(status.shape, 0.5), margin, np.arange(10) * 0.1,
        np.arange(8) * 0.2, REGULAR_MEGNO, 3,
    )  # fmt: skip
    (bud,) = report.buds
    assert bud.regular == pytest.approx(0.9) and bud.area == pytest.approx(10 * 0.02)
    assert bud.fraction == pytest.approx(10 / 80) and len(report.edge.rows) == 3
    assert report.sea_regular == 0.0 and report.sea_megno[2] == 12.0


def test_buds_command_reports_the_bud_regular_and_writes_the_figure(
    write_config, tmp_path: Path, capsys
) -> None:
    # The upper bud at 32 x 32 over 1.1..2.2 x 0.8..1.7 over the seed's 25 s: bud and sea.
    config = write_config(
        "bud", metrics=CHAOS, flip={"t_max": 25.0},
        grid={"theta1": [-2.2, 2.2], "theta2": [-1.7, 1.7], "resolution": [40, 30], "tile": 10},
    )  # fmt: skip
    assert main(["run", str(config)]) == 0
    store = tmp_path / "bud.zarr"
    capsys.readouterr()
    out = tmp_path / "renders"
    assert (
        main(["buds", str(store), "--min-cells", "4", "--section-time", "60", "-o", str(out)]) == 0
    )
    text = capsys.readouterr().out
    assert "bud 1 at θ = (" in text and "chaotic sea" in text
    summary = json.loads((out / "bud-buds.json").read_text())
    bud = summary["buds"][0]
    assert bud["regular_fraction"] > 0.9  # the buds are regular ...
    assert summary["sea"]["regular_fraction"] < 0.2  # ... the sea is not
    assert 0.5 < summary["sea"]["lyapunov_quantiles"][2] < 5.0  # a few 1/s
    assert math.isclose(bud["centre"][0], 1.6, abs_tol=0.4)
    assert np.asarray(Image.open(out / "bud-buds.png")).shape[1] > 800
    plain = write_config("plain")
    assert main(["run", str(plain)]) == 0
    assert main(["buds", str(tmp_path / "plain.zarr")]) == 2
    assert "holds no megno" in capsys.readouterr().err


def test_buds_help_shows_an_example_and_bad_options_are_one_line(capsys, tmp_path) -> None:
    assert main(["buds", "--help"]) == 0
    assert "Example:  dpfractal buds " in capsys.readouterr().out
    assert main(["buds", str(tmp_path / "none.zarr"), "--depth", "2"]) == 2
    assert capsys.readouterr().err.startswith("error: ")
