"""Zoom anywhere, in a real headless Chromium: a link 100x deeper than a tiny map's cells gets
live detail from a real LocalCluster, exact to `kernels.flip_times`; panning away cancels the
tiles that left the view; a later server serves the link from the cache, with no new tasks.

The explorers use `--scheduler` with a cluster this module owns, so the tests can count what
its scheduler does.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from browser import (
    CHROMIUM,
    Outside,
    chromium,
    explorer,
    frame_box,
    open_page,
    screenshot,
    wait_for_draw,
)
from conftest import tiny_config, wait_for

import kernels
from pipeline.cli import main
from pipeline.config import load_job
from pipeline.explorer.cache import cache_size
from pipeline.explorer.detail import plan_detail
from pipeline.explorer.quadtree import PLANE, QUAD_CELLS, level_for
from pipeline.pictures import Frame, Window, open_levels, read_map_info, render_frame, shade_times
from pipeline.tiling import centres

pytestmark = pytest.mark.skipif(
    not CHROMIUM.exists(), reason="needs Debian's chromium (.ci/run installs it with apt-get)"
)

SIZE = 200  # the map's frame, px
CELLS = 64  # the stored map's cells along each axis
TOLERANCE = 3


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("zoom")
    config = tiny_config(
        folder / "map.zarr", flip={"t_max": 3.0}, grid={"resolution": [CELLS, CELLS], "tile": 16}
    )
    path = folder / "map.yaml"
    path.write_text(yaml.safe_dump(config))
    assert main(["run", str(path)]) == 0
    return folder / "map.zarr"


@pytest.fixture(scope="module")
def cluster():
    """(scheduler address, client) of a one-worker LocalCluster on 127.0.0.1."""
    from distributed import Client

    from pipeline.compute.cluster import local_cluster

    with local_cluster(1) as local, Client(local, set_as_default=False) as client:
        yield local.scheduler_address, client


@pytest.fixture(scope="module")
def browser():
    with chromium() as browser:
        yield browser


def _bud_edge(store: Path) -> tuple[float, float]:
    """A stored cell of the upper bud (never flips, outside the island) beside a flipping one."""
    root = open_levels(store)[0]
    status = root["status"].values
    theta1, theta2 = root["theta1"].values, root["theta2"].values
    for r in range(1, CELLS - 1):
        for c in range(1, CELLS - 1):
            if 1.1 < theta1[c] < 2.2 and 0.8 < theta2[r] < 1.7 and status[r, c] == 2:
                if status[r, c + 1] == 1 or status[r + 1, c] == 1:
                    return float(theta1[c]), float(theta2[r])
    raise AssertionError("no bud edge in the stored map")


def _deep_window(store: Path) -> Window:
    """A view whose pixels are 1/100 of the stored cells, centred on the bud's edge."""
    x, y = _bud_edge(store)
    half = SIZE * (2 * math.pi / CELLS) / 100 / 2
    return Window((x - half, x + half), (y - half, y + half))


def _link(url: str, window: Window) -> str:
    (a, b), (c, d) = window.theta1, window.theta2
    return f"{url}?theta1={a!r},{b!r}&theta2={c!r},{d!r}&layer=flip_time&scale=log"


def _state(page) -> str:
    return page.evaluate("() => Bokeh.documents[0].get_model_by_name('state').text")


def _wait_complete(page, timeout_s: float = 120) -> str:
    page.wait_for_function(
        "() => { const s = Bokeh.documents[0] && Bokeh.documents[0].get_model_by_name('state');"
        " return s && s.text.includes('live detail complete'); }",
        timeout=timeout_s * 1000,
    )
    page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
    return _state(page)


def _transitions(client) -> int:
    return client.run_on_scheduler(lambda dask_scheduler: dask_scheduler.transition_counter)


def _tile_keys(client) -> set[str]:
    """Keys of live tiles in the scheduler's transition log (not a new server's warm-ups)."""
    return client.run_on_scheduler(
        lambda dask_scheduler: {
            str(entry[0])
            for entry in dask_scheduler.transition_log
            if str(entry[0]).startswith("live-L")
        }
    )


def _settled(client) -> int:
    """The scheduler's transition count once it has stayed put for a second."""
    last = _transitions(client)
    while True:
        time.sleep(1.0)
        now = _transitions(client)
        if now == last and _tasks(client, tuple(range(40))) == 0:
            return now
        last = now


def _distinct(row: np.ndarray) -> int:
    return len({tuple(p) for p in row})


def test_a_link_deeper_than_the_map_gains_exact_live_detail(store, cluster, browser) -> None:
    address, client = cluster
    window = _deep_window(store)
    outside = Outside()
    with explorer(store, "--size", str(SIZE), "--scheduler", address) as url:
        page = open_page(browser, _link(url, window), outside)
        _wait_complete(page)
        shown = screenshot(page)
        left, top, width, height = frame_box(page)
        frame = shown[top : top + height, left : left + width]
        assert (width, height) == (SIZE, SIZE)
        assert "theta1=" in page.url  # the page keeps its link
    levels = open_levels(store)
    info = read_map_info(levels[0])
    scale = info.colour_scale()
    stored = render_frame(levels, Frame(window, SIZE, SIZE), info, scale).rgba[::-1, :, :3]
    middle = SIZE // 2
    assert _distinct(frame[middle, 2:-2]) > 3 * _distinct(stored[middle, 2:-2])
    # Pixels whose 3 x 3 neighbourhood is one colour are the colour of flip_times at the centre
    # of the finest quadtree cell holding the pixel's centre.
    job = load_job(tiny_config(store, flip={"t_max": 3.0}))
    level = level_for(
        min(window.theta1[1] - window.theta1[0], window.theta2[1] - window.theta2[0]) / SIZE
    )
    n = QUAD_CELLS << level
    step = (PLANE[1] - PLANE[0]) / n
    picks = []
    for r in range(3, SIZE - 3, 7):
        for c in range(3, SIZE - 3, 11):
            block = frame[r - 1 : r + 2, c - 1 : c + 2].reshape(-1, 3)
            if np.all(block == block[0]):
                picks.append((r, c))
    assert len(picks) > 50
    theta1, theta2 = [], []
    for r, c in picks:
        x = window.theta1[0] + (c + 0.5) * (window.theta1[1] - window.theta1[0]) / SIZE
        y = window.theta2[1] - (r + 0.5) * (window.theta2[1] - window.theta2[0]) / SIZE
        i, j = math.floor((x - PLANE[0]) / step), math.floor((y - PLANE[0]) / step)
        theta1.append(centres(PLANE, n, i, i + 1)[0])
        theta2.append(centres(PLANE, n, j, j + 1)[0])
    times = kernels.flip_times(np.array(theta1), np.array(theta2), **job.kernel_kwargs())
    expected = shade_times(times.astype(np.float32), scale)[:, :3]
    got = np.array([frame[r, c] for r, c in picks])
    close = np.all(np.abs(got.astype(int) - expected.astype(int)) <= TOLERANCE, axis=-1)
    assert np.mean(close) > 0.97, np.mean(close)
    assert len({tuple(p) for p in expected}) >= 3
    assert outside.urls == []
    assert cache_size(store) > 0


def _tasks(client, levels: tuple[int, ...]) -> int:
    """Tasks the scheduler holds for live tiles of these quadtree levels."""
    prefixes = tuple(f"live-L{level}-" for level in levels)

    def count(dask_scheduler) -> int:
        return sum(str(key).startswith(prefixes) for key in dask_scheduler.tasks)

    return client.run_on_scheduler(count)


def test_panning_away_mid_computation_cancels_the_tiles_that_left(store, cluster, browser) -> None:
    address, client = cluster
    # A long strip along the bud's edge at four times the first test's depth: many tiles.
    x, y = _bud_edge(store)
    half = SIZE * (2 * math.pi / CELLS) / 400 / 2
    window = Window((x - 16 * half, x + 16 * half), (y - half, y + half))
    info = read_map_info(open_levels(store)[0])
    detail = plan_detail(window, SIZE, SIZE, info.extent, info.shape)
    levels = tuple(detail.levels)
    outside = Outside()
    with explorer(store, "--size", str(SIZE), "--scheduler", address) as url:
        page = open_page(browser, _link(url, window), outside)
        wait_for_draw(page, None, "computing", timeout_s=60)
        wait_for(lambda: _tasks(client, levels) >= 4, 60, "tiles to compute")
        page.evaluate(
            "() => { const p = Bokeh.documents[0].get_model_by_name('map');"
            " p.x_range.setv({start: -3, end: 3}); p.y_range.setv({start: -3, end: 3}); }"
        )
        wait_for(lambda: _tasks(client, levels) == 0, 10, "the stale tasks to be cancelled")
        _wait_complete(page)  # the new view's own (coarse) detail
    # Cancelled, not finished: the cache holds fewer of the old view's tiles than it wanted.
    cache = store.with_name("map.live.zarr")
    cached = sum(
        (cache / f"L{t.level}" / "check" / "c" / str(t.row) / str(t.col)).exists()
        for t in detail.tiles
    )
    assert cached < len(detail.tiles) / 2, (cached, len(detail.tiles))
    assert outside.urls == []


def test_a_later_server_serves_a_viewed_link_from_the_cache(store, cluster, browser) -> None:
    address, client = cluster
    outside = Outside()
    _settled(client)  # the cancelled tasks of the test before have come and gone
    before = _tile_keys(client)
    with explorer(store, "--size", str(SIZE), "--scheduler", address) as url:
        page = open_page(browser, _link(url, _deep_window(store)), outside)
        state = _wait_complete(page, 60)
    assert _tile_keys(client) <= before, state  # no tile computed: all read from the cache
    assert outside.urls == []
