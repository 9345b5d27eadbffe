"""The explore command's bad input, the explorer's view of a store, and the dask dashboard."""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import urllib.request
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
import zarr

from pipeline.cli import main
from pipeline.compute import cluster_client, dashboard_link
from pipeline.config import Cluster, load_job
from pipeline.explorer import MapView, swing
from pipeline.pictures import Window


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from conftest import tiny_config

    folder = tmp_path_factory.mktemp("view")
    job = load_job(tiny_config(folder / "map.zarr"))
    from pipeline.compute import run_job

    run_job(job)
    return folder / "map.zarr"


def test_explore_refuses_a_missing_store_and_bad_options_in_one_line(tmp_path, capsys) -> None:
    assert main(["explore", str(tmp_path / "nothing.zarr"), "--no-browser"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "no such store" in err[0]
    assert main(["explore", str(tmp_path), "--port", "70000", "--no-browser"]) == 2
    assert "--port" in capsys.readouterr().err


def test_the_cell_under_the_pointer_is_the_stored_one(store: Path) -> None:
    view = MapView(store)
    times = zarr.open_group(store, mode="r")["flip_time"][:]
    root = xr.open_zarr(store)
    row, col = 20, 5
    cell = view.cell(float(root["theta1"][col]) + 0.01, float(root["theta2"][row]) - 0.01)
    assert (cell.row, cell.col) == (row, col)
    assert cell.flip_time == float(times[row, col]) or math.isnan(times[row, col])
    assert view.cell(10.0, 0.0) is None


def test_an_extra_per_cell_array_becomes_a_layer(store: Path, tmp_path: Path) -> None:
    import shutil

    copy = tmp_path / "layers.zarr"
    shutil.copytree(store, copy)
    group = zarr.open_group(copy, mode="r+")
    values = np.linspace(0.0, 1.0, 32 * 32, dtype=np.float32).reshape(32, 32)
    extra = group.create_array(
        "megno", shape=(32, 32), chunks=(8, 8), dtype="f4", dimension_names=("theta2", "theta1")
    )
    extra[:] = values
    with pytest.warns(UserWarning, match="Consolidated metadata"):
        zarr.consolidate_metadata(copy)  # as a metric's writer would, to show the new array
    view = MapView(copy)
    assert [layer.name for layer in view.layers] == ["flip_time", "megno"]
    assert view.layer("megno").span == (0.0, 1.0)
    window = view.info.extent
    rgba, _ = view.picture(window, 32, 32, view.info.colour_scale(), layer="megno")
    # Rows bottom to top: the value rises along each row and up the map, so does brightness.
    brightness = rgba[..., :3].astype(int).sum(axis=-1)
    assert brightness[-1, -1] > brightness[0, 0]
    assert view.cell(0.0, 0.0).layers["megno"] == pytest.approx(values[16, 16])
    half = Window((window.theta1[0], 0.0), window.theta2)
    assert view.picture(half, 16, 32, view.info.colour_scale(), layer="megno")[0].shape[:2] == (
        32,
        16,
    )


def test_the_pendulum_panel_plays_until_just_after_the_flip(store: Path) -> None:
    view = MapView(store)
    times = zarr.open_group(store, mode="r")["flip_time"][:]
    row, col = np.argwhere(np.isfinite(times))[len(np.argwhere(np.isfinite(times))) // 2]
    cell = view.cell(float(view.root["theta1"][col]), float(view.root["theta2"][row]))
    assert math.isfinite(cell.flip_time)
    motion = swing(cell.theta1, cell.theta2, cell.flip_time, view.info.physics, view.info.t_max)
    assert motion.times[-1] == pytest.approx(min(cell.flip_time + 2.0, view.info.t_max))
    assert motion.times[motion.flip_index] >= cell.flip_time
    x, y = motion.arms(0)
    assert (x[0], y[0]) == (0.0, 0.0)
    assert math.hypot(x[1], y[1]) == pytest.approx(1.0)
    # The second arm goes over the top at the flip: |θ2| reaches π.
    assert np.max(np.abs(motion.theta2[: motion.flip_index + 1])) >= math.pi - 0.05


def test_a_local_clusters_dashboard_link_answers(capsys) -> None:
    with cluster_client(Cluster(workers=1)) as client:
        link = dashboard_link(client)
        assert link is not None and link.startswith("http://127.0.0.1:")
        with urllib.request.urlopen(link, timeout=30) as page:
            assert page.status == 200 and b"Dask" in page.read()
    assert dashboard_link(None) is None


def test_the_explorer_reads_a_store_on_s3_as_a_local_one(s3, store: Path) -> None:
    from conftest import tiny_config

    from pipeline.compute import run_job

    url = s3.url("map.zarr")
    run_job(load_job(tiny_config(url)))
    remote, local = MapView(url), MapView(store)
    scale = local.info.colour_scale()
    window = Window((-1.0, 2.0), (-0.5, 2.5))
    assert np.array_equal(
        remote.picture(window, 40, 40, scale)[0], local.picture(window, 40, 40, scale)[0]
    )
    assert remote.cell(1.0, 1.2) == local.cell(1.0, 1.2)
    assert not remote.changed() and remote.pending_fraction() == 0.0


def test_explore_refuses_bad_live_detail_options_in_one_line(store: Path, capsys) -> None:
    for options, word in [
        (["--workers", "0"], "--workers"),
        (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "--scheduler"),
        (["--cache-limit", "lots"], "--cache-limit"),
        (["--window", "nowhere"], "--window"),
    ]:
        assert main(["explore", str(store), "--no-browser", *options]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: ") and word in err[0], err


@pytest.mark.parametrize(
    ("number", "status", "options"),
    [(signal.SIGTERM, 143, ["--workers", "1"]), (signal.SIGINT, 130, ["--no-compute"])],
)
def test_a_signal_stops_the_explorer_quietly(
    store: Path, number: int, status: int, options: list[str]
) -> None:
    # The real console script, as a service manager or a terminal stops it; with live detail
    # it first starts a LocalCluster and names its dashboard.
    command = [str(Path(sys.executable).with_name("dpfractal")), "explore", str(store)]
    server = subprocess.Popen(
        [*command, "--no-browser", "--port", "0", *options],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert server.stdout is not None
        line = server.stdout.readline()  # blocks until the server is up (or has died)
        if "--workers" in options:
            assert line.startswith("dask dashboard at http://127.0.0.1:"), line
            line = server.stdout.readline()
        assert line.startswith("explorer at http://127.0.0.1:"), line + server.stderr.read()
        url = line.split()[2]
        if number == signal.SIGTERM:  # a service manager stops a server with pages open
            with urllib.request.urlopen(url, timeout=60) as page:
                assert page.status == 200
        server.send_signal(number)
        out, err = server.communicate(timeout=60)
    finally:
        server.kill()
    assert server.returncode == status
    assert err == ""


def test_explore_window_opens_the_page_at_that_named_zoom(tmp_path: Path) -> None:
    from browser import CHROMIUM, Outside, chromium, explorer, open_page, wait_for_draw
    from conftest import tiny_config

    if not CHROMIUM.exists():
        pytest.skip("needs Debian's chromium (.ci/run installs it with apt-get)")
    corner = {"theta1": [0.25, 1.5], "theta2": [-2.0, -0.5]}
    job = load_job(tiny_config(tmp_path / "zooms.zarr", zooms={"corner": corner}))
    from pipeline.compute import run_job

    run_job(job)
    outside = Outside()
    with (
        chromium() as browser,
        explorer(tmp_path / "zooms.zarr", "--window", "corner", "--no-compute") as url,
    ):
        page = open_page(browser, url, outside)
        state = wait_for_draw(page, None, "view")
        ranges = page.evaluate(
            "() => { const p = Bokeh.documents[0].get_model_by_name('map');"
            " return [p.x_range.start, p.x_range.end, p.y_range.start, p.y_range.end]; }"
        )
        # A link still wins over --window.
        linked = open_page(browser, f"{url}?theta1=-1,1&theta2=-1,1", outside)
        assert "view 2 × 2 rad" in wait_for_draw(linked, None, "view")
    assert ranges == [0.25, 1.5, -2.0, -0.5]
    assert state.startswith("view 1.25 × 1.5 rad"), state
    assert outside.urls == []
