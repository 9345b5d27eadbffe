"""The explorer in a real headless Chromium: what a person sees, by pixel colours in screenshots.

One store (384 x 384 cells, with its pyramid) and one explorer serve the tests in order: the
first view, the zoom into the upper bud, hover and click. Screenshots of each step are written
under the test's temporary folder (and copied to $DPFRACTAL_SCREENSHOTS when it is set).
"""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from browser import (
    CHROMIUM,
    DPFRACTAL,
    Outside,
    chromium,
    explorer,
    frame_box,
    model_text,
    open_page,
    screenshot,
    wait_for_draw,
)
from conftest import tiny_config, wait_for

from pipeline.cli import main
from pipeline.pictures import Frame, Window, open_levels, read_map_info, render_frame, shade_times
from pipeline.pictures.colours import PENDING_RGBA

pytestmark = pytest.mark.skipif(
    not CHROMIUM.exists(), reason="needs Debian's chromium (.ci/run installs it with apt-get)"
)

SIZE = 192  # the map's frame on the page, px: half the store's cells, so the first view is level 1
BUD = Window((1.1, 2.2), (0.8, 1.7))
TOLERANCE = 3  # per channel, for what the screen compositor may round


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("explorer")
    config = tiny_config(
        folder / "map.zarr",
        flip={"t_max": 5.0},
        grid={"resolution": [384, 384], "tile": 64},
        zooms={"upper-bud": {"theta1": list(BUD.theta1), "theta2": list(BUD.theta2)}},
    )
    path = folder / "map.yaml"
    path.write_text(yaml.safe_dump(config))
    assert main(["run", str(path)]) == 0
    assert main(["pyramid", str(folder / "map.zarr")]) == 0
    return folder / "map.zarr"


@pytest.fixture(scope="module")
def browser():
    """One headless Chromium for the module (playwright's sync API allows one at a time)."""
    with chromium() as browser:
        yield browser


@pytest.fixture(scope="module")
def session(browser, store: Path, tmp_path_factory: pytest.TempPathFactory):
    """(page, outside requests, screenshot folder, store): one page kept across the tests."""
    shots = tmp_path_factory.mktemp("screenshots")
    outside = Outside()
    # --no-compute: the explorer of the stored map alone, as before live detail (and no cluster).
    with explorer(store, "--size", str(SIZE), "--no-compute") as url:
        page = open_page(browser, url, outside)
        wait_for_draw(page, None, "view")
        yield page, outside, shots, store


def _frame(image: np.ndarray, box: tuple[int, int, int, int]) -> np.ndarray:
    left, top, width, height = box
    return image[top : top + height, left : left + width]


def _aligned(image: np.ndarray, box: tuple[int, int, int, int], expected: np.ndarray) -> np.ndarray:
    """The frame's pixels where they best fit `expected`, within 2 px of the reported frame.

    Bokeh places the image within a pixel of its frame's box (a border line may cover an edge
    row); the colours are then compared pixel for pixel.
    """
    left, top, width, height = box
    crops = [
        image[top + dy : top + dy + height, left + dx : left + dx + width]
        for dy in range(-2, 3)
        for dx in range(-2, 3)
    ]
    return max(crops, key=lambda crop: np.mean(_close(crop, expected)))


def _close(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.all(np.abs(a.astype(int) - b.astype(int)) <= TOLERANCE, axis=-1)


def _row_changes(image: np.ndarray) -> int:
    return int(np.sum(np.any(image[:, 1:] != image[:, :-1], axis=-1)))


def test_the_first_view_shows_the_stored_cells_through_the_colour_scale(session) -> None:
    page, outside, shots, store = session
    image = screenshot(page, shots / "1-first-view.png")
    box = frame_box(page)
    assert box[2:] == (SIZE, SIZE)
    levels = open_levels(store)
    info = read_map_info(levels[0])
    assert len(levels) > 1
    render = render_frame(levels, Frame(info.extent, SIZE, SIZE), info, info.colour_scale())
    shown = _aligned(image, box, render.rgba[..., :3])
    assert np.mean(_close(shown, render.rgba[..., :3])) > 0.97
    cells = levels[0]["flip_time"].values
    colours = shade_times(cells, info.colour_scale())[..., :3]
    # Cells whose 2 x 2 block (one pixel of this view, from level 1) is of one colour: the pixel
    # must be that colour. Rows of the screen run down, θ2 up.
    blocks = colours.reshape(SIZE, 2, SIZE, 2, 3)
    uniform = np.all(blocks == blocks[:, :1, :, :1], axis=(1, 3, 4))
    pixel = blocks[:, 0, :, 0]
    # ... and so are its eight neighbours: the compositor may blend a pixel with the next one.
    same = np.ones_like(uniform)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            shifted = np.roll(np.roll(pixel, dr, 0), dc, 1)
            same &= np.roll(np.roll(uniform, dr, 0), dc, 1) & np.all(shifted == pixel, axis=-1)
    uniform = same
    uniform[:2] = uniform[-2:] = uniform[:, :2] = uniform[:, -2:] = False  # border lines
    rows, cols = np.nonzero(uniform)
    picks = np.linspace(0, len(rows) - 1, 12).astype(int)
    for row, col in zip(rows[picks], cols[picks], strict=True):
        expected = colours[2 * row, 2 * col]
        assert _close(shown[SIZE - 1 - row, col], expected), (row, col, expected)
    island = shown[SIZE // 2, SIZE // 2]  # (0, 0): in the energy island, never flips
    assert tuple(island) == (0, 0, 0)
    assert len({tuple(shown[SIZE - 1 - r, c]) for r, c in zip(rows, cols, strict=True)}) >= 4
    assert outside.urls == []


def test_zooming_into_the_upper_bud_redraws_it_finer_and_without_grey(session) -> None:
    page, outside, shots, store = session
    levels = open_levels(store)
    info = read_map_info(levels[0])
    whole = render_frame(levels, Frame(info.extent, SIZE, SIZE), info, info.colour_scale())
    before = _aligned(screenshot(page), frame_box(page), whole.rgba[..., :3])
    state = page.evaluate("() => Bokeh.documents[0].get_model_by_name('state').text")
    page.get_by_role("button", name="upper-bud").click()
    wait_for_draw(page, state, "1.1 × 0.9 rad")
    expected = render_frame(levels, Frame(BUD, SIZE, SIZE), info, info.colour_scale()).rgba
    zoomed = _aligned(
        screenshot(page, shots / "2-upper-bud.png"), frame_box(page), expected[..., :3]
    )
    assert np.mean(_close(zoomed, expected[..., :3])) > 0.97
    # The same window as the first view drew it, magnified to this size: coarser.
    a, b = info.extent.theta1
    centres = (np.arange(SIZE) + 0.5) / SIZE
    cols = np.floor((BUD.theta1[0] + centres * 1.1 - a) / (b - a) * SIZE).astype(int)
    rows = np.floor((info.extent.theta2[1] - (BUD.theta2[1] - centres * 0.9)) / (b - a) * SIZE)
    magnified = before[rows.astype(int)][:, cols]
    # It misses the render of this window several times as often as the zoomed picture does.
    coarse_miss = 1 - np.mean(_close(magnified, expected[..., :3]))
    assert coarse_miss > 3 * (1 - np.mean(_close(zoomed, expected[..., :3])))
    assert _row_changes(zoomed) > 1.5 * _row_changes(magnified)
    # No grey (not computed) anywhere in the picture: only the edge row a border line covers.
    grey = np.all(np.abs(zoomed.astype(int) - PENDING_RGBA[:3]) <= TOLERANCE, axis=-1)
    assert grey[1:-1, 1:-1].sum() == 0, "grey in a complete map"
    assert outside.urls == []


def test_hover_shows_the_stored_cell_and_a_click_plays_its_pendulum(session) -> None:
    page, outside, shots, store = session
    root = open_levels(store)[0]
    left, top, width, height = frame_box(page)
    window = page.evaluate(
        "() => { const p = Bokeh.documents[0].get_model_by_name('map');"
        " return [p.x_range.start, p.x_range.end, p.y_range.start, p.y_range.end]; }"
    )
    times = root["flip_time"].values
    theta1, theta2 = root["theta1"].values, root["theta2"].values
    # A flipping cell inside the view, a few cells from its edges.
    c0, c1 = np.searchsorted(theta1, window[:2])
    r0, r1 = np.searchsorted(theta2, window[2:])
    row, col = next(
        (r, c)
        for r in range(r0 + 3, r1 - 3)
        for c in range(c0 + 3, c1 - 3)
        if math.isfinite(times[r, c])
    )
    x = left + (theta1[col] - window[0]) / (window[1] - window[0]) * width
    y = top + (window[3] - theta2[row]) / (window[3] - window[2]) * height
    page.mouse.move(x - 3, y - 3)
    page.mouse.move(x, y, steps=3)
    page.wait_for_function(
        "(t) => Bokeh.documents[0].get_model_by_name('readout').text.includes(t)",
        arg=f"θ1 = {theta1[col]:.6f} rad",
    )
    text = model_text(page, "readout")  # the readout beside the map, as the page shows it
    assert f"θ2 = {theta2[row]:.6f} rad" in text
    assert f"flip time = {float(times[row, col]):.6g} s" in text and "status = flipped" in text
    screenshot(page, shots / "3-hover.png")
    page.mouse.click(x, y)
    page.wait_for_function(
        "() => Bokeh.documents[0].get_model_by_name('pendulum-caption').text.includes('flips at')"
    )
    page.wait_for_timeout(300)
    box = frame_box(page, "arms")
    first = _frame(screenshot(page, shots / "4-pendulum-a.png"), box)
    page.wait_for_timeout(400)
    second = _frame(screenshot(page, shots / "5-pendulum-b.png"), box)
    arm = np.all(np.abs(first.astype(int) - (31, 59, 115)) < 40, axis=-1)  # the arms' blue
    assert arm.sum() > 30 or np.all(np.abs(first.astype(int) - (214, 39, 40)) < 40, -1).sum() > 30
    assert np.sum(np.any(first != second, axis=-1)) > 50, "the pendulum does not move"
    assert outside.urls == []


@pytest.mark.slow  # about 40 s: a run long enough to watch, a second explorer and browser page
def test_a_store_being_written_gains_coloured_area_on_the_page(browser, tmp_path: Path) -> None:
    config = tiny_config(
        tmp_path / "live.zarr",
        # Slow on purpose (minutes on 2 cores, even with kernel 2.1.0): the test watches it,
        # then stops it.
        flip={"t_max": 400.0},
        grid={"resolution": [1024, 1024], "tile": 32},
    )
    path = tmp_path / "live.yaml"
    path.write_text(yaml.safe_dump(config))
    run = subprocess.Popen(
        [str(DPFRACTAL), "run", str(path)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    outside = Outside()
    try:
        wait_for(lambda: (tmp_path / "live.zarr" / "status" / "c").exists(), 60, "the store")
        with explorer(tmp_path / "live.zarr", "--refresh", "0.3", "--no-compute") as url:
            page = open_page(browser, url, outside)
            state = wait_for_draw(page, None, "view")
            box = frame_box(page)
            grey = []
            for step in (1, 2):
                shown = _frame(screenshot(page, tmp_path / f"live-{step}.png"), box)
                grey.append(np.mean(np.all(shown == PENDING_RGBA[:3], axis=-1)))
                if step == 1:
                    time.sleep(2.0)
                    state = wait_for_draw(page, state, "not computed")
        assert run.poll() is None or grey[1] < grey[0], "the run ended too soon to watch"
        assert 0 < grey[0] and grey[1] < grey[0] - 0.02, grey
        assert outside.urls == []
    finally:
        if run.poll() is None:
            os.killpg(run.pid, signal.SIGKILL)
        run.wait()


def test_the_tile_viewer_shows_its_tiles_offline(browser, store: Path, tmp_path: Path) -> None:
    from PIL import Image

    assert main(["pyramid", str(store), "--tiles", "--out", str(tmp_path)]) == 0
    page_file = tmp_path / "tiles" / "index.html"
    assert not re.search(r"https?://", page_file.read_text())
    outside = Outside()
    page = open_page(browser, page_file.as_uri(), outside, width=512, height=512)
    page.wait_for_function("() => document.getElementById('map').width === 512")
    page.wait_for_timeout(500)
    shown = screenshot(page, tmp_path / "viewer.png")
    page.close()
    # 512 px shows zoom 1: tile (1, 0, 0) is the top left quarter, at one pixel per tile pixel.
    with Image.open(tmp_path / "tiles" / "1" / "0" / "0.png") as tile:
        expected = np.asarray(tile.convert("RGB"))
    assert np.mean(_close(shown[:256, :256], expected)) > 0.99
    assert outside.urls == []
