"""Live detail without a browser: the quadtree, the plan of a view, the cache, the link, and
tiles computed on a real LocalCluster against `kernels.flip_times` itself."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import tiny_config, wait_for

import kernels
from pipeline.config import load_job
from pipeline.explorer.cache import LiveCache, cache_size, live_cache_path
from pipeline.explorer.detail import Canvas, Detail, paint_detail, plan_detail
from pipeline.explorer.link import parse_link
from pipeline.explorer.live import LiveTiles, tile_times
from pipeline.explorer.overlay import REPAINT_S, Throttle
from pipeline.explorer.quadtree import PLANE, QUAD_CELLS, QuadTile, level_for, plan_view
from pipeline.pictures import ColourScale, Window, shade_times


@pytest.fixture(scope="module")
def job(tmp_path_factory: pytest.TempPathFactory):
    folder = tmp_path_factory.mktemp("live")
    return load_job(tiny_config(folder / "map.zarr", flip={"t_max": 2.0}))


@pytest.fixture(scope="module")
def client():
    from distributed import Client

    from pipeline.compute.cluster import local_cluster

    with local_cluster(1) as cluster, Client(cluster, set_as_default=False) as client:
        yield client


def test_a_tiles_cell_centres_come_from_global_indices_and_stay_distinct_at_1e_9_rad() -> None:
    level = level_for(1e-9 / 600)
    tile = plan_view((1.6, 1.6 + 1e-9), (1.2, 1.2 + 1e-9), level)[0]
    theta1, theta2 = tile.axes()
    assert np.all(np.diff(theta1) > 0) and np.all(np.diff(theta2) > 0)
    assert np.allclose(np.diff(theta1), tile.step, rtol=1e-3)
    a, b, c, d = tile.bounds()
    assert a < 1.6 + 0.5e-9 < b and c < 1.2 + 0.5e-9 < d
    # The same tile asked for by another view is the same numbers.
    again = plan_view((a, b), (c, d), level)
    assert tile in again
    np.testing.assert_array_equal(again[again.index(tile)].axes()[0], theta1)


def test_a_views_tiles_cover_it_nearest_the_centre_first() -> None:
    window = ((0.3, 0.9), (-0.2, 0.1))
    tiles = plan_view(*window, 4)
    side = (PLANE[1] - PLANE[0]) / 16
    assert len(tiles) == len({t.col for t in tiles}) * len({t.row for t in tiles})
    assert min(t.bounds()[0] for t in tiles) <= 0.3 and max(t.bounds()[1] for t in tiles) >= 0.9
    assert all(abs(t.bounds()[1] - t.bounds()[0] - side) < 1e-12 for t in tiles)
    middle = (0.6, -0.05)
    a, b, c, d = tiles[0].bounds()
    assert a <= middle[0] < b and c <= middle[1] < d
    assert plan_view((4.0, 5.0), (4.0, 5.0), 3) == []  # off the plane


def test_a_view_finer_than_the_map_wants_a_quarter_resolution_pass_then_the_full_one() -> None:
    stored = Window((-math.pi, math.pi), (-math.pi, math.pi))
    assert plan_detail(stored, 64, 64, stored, (128, 128)).passes == ()
    deep = Window((1.60, 1.62), (1.20, 1.22))
    detail = plan_detail(deep, 200, 200, stored, (128, 128))
    full = level_for(0.02 / 200)
    assert detail.levels == [full - 2, full]  # cells 4x a full cell's side: 1/16 of the work
    assert 2 * math.pi / (QUAD_CELLS << full) <= 0.02 / 200
    # Just finer than the store: the first pass is the level between, never coarser than it.
    cells = round((QUAD_CELLS << (full - 1)) / 1.5)  # stored cells 1.5x a level full-1 cell
    assert plan_detail(deep, 200, 200, stored, (cells, cells)).levels == [full - 1, full]
    past = Window((3.0, 3.3), (0.0, 0.3))  # past the map's edge: detail although coarse
    assert plan_detail(past, 4, 4, Window((-1.0, 1.0), (-1.0, 1.0)), (400, 400)).passes


def test_the_cache_round_trips_a_tile_and_refuses_a_damaged_one(tmp_path: Path) -> None:
    path = live_cache_path(tmp_path / "map.zarr")
    assert path == tmp_path / "map.live.zarr" and cache_size(tmp_path / "map.zarr") is None
    cache = LiveCache(path, "hash-a")
    tile = QuadTile(5, 17, 20)
    values = np.random.default_rng(1).random((QUAD_CELLS, QUAD_CELLS)).astype(np.float32)
    values[3, 4] = np.inf
    assert cache.read(tile) is None
    cache.write(tile, values)
    np.testing.assert_array_equal(LiveCache(path, "hash-a").read(tile), values)
    assert cache_size(tmp_path / "map.zarr") > 0
    data = path / "L5" / "flip_time" / "c" / "17" / "20"
    data.write_bytes(data.read_bytes()[:-8] + b"\0" * 8)
    assert LiveCache(path, "hash-a").read(tile) is None
    cache.write(tile, values)
    assert LiveCache(path, "hash-b").read(tile) is None  # another job's cache starts afresh


def test_the_cache_drops_the_least_recently_used_tiles_past_its_limit(tmp_path: Path) -> None:
    cache = LiveCache(tmp_path / "map.live.zarr", "h", limit=2**40)
    rng = np.random.default_rng(2)
    tiles = [QuadTile(3, 0, col) for col in range(6)]
    for tile in tiles:
        cache.write(tile, rng.random((QUAD_CELLS, QUAD_CELLS)).astype(np.float32))
        time.sleep(0.02)  # distinct access times
    cache.read(tiles[0])  # used again: now the most recent
    one = cache_size(tmp_path / "map.zarr") / 6
    cache.limit = int(4 * one)
    assert cache.evict() >= 2
    assert cache.read(tiles[0]) is not None
    assert cache.read(tiles[1]) is None and cache.read(tiles[2]) is None
    assert cache_size(tmp_path / "map.zarr") <= 0.9 * 4 * one + 1000


def test_a_link_names_a_window_layer_and_scale() -> None:
    link = parse_link({"theta1": "1.60,1.62", "theta2": "1.2,1.22", "scale": "linear"})
    assert link.window == Window((1.60, 1.62), (1.2, 1.22)) and link.scale == "linear"
    assert parse_link({"theta1": "2,1", "theta2": "0,1"}).window is None


def test_a_live_tile_holds_flip_times_at_its_centres_bit_for_bit(job, client) -> None:
    live = LiveTiles(client, job, cache=None)
    tile = plan_view((1.60, 1.62), (1.20, 1.22), 7)[0]
    heard = []
    assert live.want("page", [tile], lambda: heard.append(1)) == 1
    wait_for(lambda: live.get(tile) is not None, 120, "the live tile")
    theta1, theta2 = tile.centres()
    expected = kernels.flip_times(theta1, theta2, **job.kernel_kwargs()).astype(np.float32)
    got = live.get(tile)
    assert got.tobytes() == expected.reshape(QUAD_CELLS, QUAD_CELLS).tobytes()
    assert got.tobytes() == tile_times(job, tile).tobytes()
    wait_for(lambda: heard, 10, "the page's notice")
    # Painted, a pixel shows the colour of the cell holding its centre.
    a, b, c, d = tile.bounds()
    window = Window((a, b), (c, d))
    scale = ColourScale(span=(0.1, 2.0))
    canvas = Canvas(np.zeros((50, 50, 4), np.uint8))
    detail = Detail(((tile,),))
    assert paint_detail(canvas, window, detail, live, scale) == (1, 1)
    x = a + 7.5 * (b - a) / 50
    y = c + 31.5 * (d - c) / 50
    cell = got[int((y - c) // tile.step), int((x - a) // tile.step)]
    np.testing.assert_array_equal(canvas.rgba[31, 7], shade_times(np.array([cell]), scale)[0])
    live.close()


def test_tiles_no_page_wants_are_cancelled_and_a_shared_tile_is_computed_once(job, client) -> None:
    live = LiveTiles(client, job, cache=None)
    far = plan_view((-0.4, 0.4), (2.0, 2.6), 8)[:12]  # slow cells, off the island
    live.want("a", far, lambda: None)
    live.want("b", far[:1], lambda: None)
    assert live.submitted == len(far)
    live.want("a", [], lambda: None)  # page a pans away: b still wants the first tile
    assert live.cancelled == len(far) - 1
    wait_for(lambda: live.get(far[0]) is not None, 120, "the shared tile")

    def held() -> dict[str, str]:
        return client.run_on_scheduler(
            lambda dask_scheduler: {str(k): t.state for k, t in dask_scheduler.tasks.items()}
        )

    try:
        wait_for(lambda: not held(), 60, "the scheduler to forget the cancelled tasks")
    except TimeoutError:
        raise AssertionError(f"the scheduler still holds {held()}") from None
    live.close()


def test_after_three_quick_zooms_no_task_of_the_earlier_views_starts(client, tmp_path) -> None:
    from distributed import get_task_stream

    # Tiles of the upper bud over 25 s: cells that never flip, a tenth of a second or more a
    # tile, so that a worker cannot finish one and start the next between two zooms.
    job = load_job(tiny_config(tmp_path / "map.zarr", flip={"t_max": 25.0}))
    live = LiveTiles(client, job, cache=None)
    wait_for(lambda: not live.warming(), 60, "the worker's warm-up")
    views = [plan_view((x, x + 0.3), (1.1, 1.4), 8)[:6] for x in (1.2, 1.6, 2.0)]
    assert not set(views[0]) & set(views[1]) and not set(views[1]) & set(views[2])
    with get_task_stream(client=client) as stream:
        for tiles in views:  # a page zooming three times in a row, each before any tile lands
            live.want("page", tiles, lambda: None)
        zoomed = time.time()
        wait_for(lambda: all(live.get(t) is not None for t in views[-1]), 120, "the last view")
    last = {f"live-{t.key}-" for t in views[-1]}
    started = [
        (min(s["start"] for s in task["startstops"] if s["action"] == "compute"), task["key"])
        for task in stream.data
        if any(s["action"] == "compute" for s in task["startstops"])
    ]
    stale = [key for start, key in started if not any(key.startswith(k) for k in last)]
    assert live.cancelled == len(views[0]) + len(views[1])
    # A task already running when its view left may finish (a thread cannot be stopped): at
    # most one per worker; nothing of the earlier views starts after the last zoom.
    assert len(stale) <= len(client.scheduler_info()["workers"]), stale
    assert all(start <= zoomed for start, key in started if key in stale)
    live.close()


def test_a_burst_of_landing_tiles_repaints_at_most_every_repaint_s_and_never_drops_the_last():
    calls: list[float] = []
    throttle = Throttle(lambda: calls.append(time.monotonic()))
    for _ in range(100):  # a burst of island tiles landing
        throttle()
    last = time.monotonic()
    wait_for(lambda: calls and calls[-1] >= last, 10, "the burst's last repaint")
    time.sleep(3 * REPAINT_S)
    assert 2 <= len(calls) < 100
    assert all(b - a >= 0.9 * REPAINT_S for a, b in zip(calls, calls[1:], strict=False))


def test_a_view_narrower_than_the_certainty_shift_says_it_shows_the_integration(
    job, client
) -> None:
    # Deep zooms are exact, but below the certainty layer's start shift ε the picture shows how
    # the integration resolves nearby starts, not physics: the page's state line says so there.
    from pipeline.explorer.overlay import DetailOverlay
    from pipeline.pictures import MapInfo

    full = (-math.pi, math.pi)
    info = MapInfo(job=job, shape=(32, 32), extent=Window(full, full))
    overlay = DetailOverlay(LiveTiles(client, job, None), info, "page")
    base = np.zeros((60, 60, 4), np.uint8)
    epsilon = job.certainty.epsilon
    for across, warned in ((epsilon / 10, True), (1e3 * epsilon, False)):
        window = Window((1.6, 1.6 + across), (1.2, 1.2 + across))
        overlay.start(window, base, info.colour_scale(), lambda: None)
        text = overlay.paint()[1]
        assert ("narrower than the certainty layer's start shift" in text) is warned, text
        assert "live detail" in text
