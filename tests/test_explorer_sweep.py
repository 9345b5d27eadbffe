"""The explorer over a sweep: a slider per swept parameter picks the map, the window stays.

Without a browser: maps picked by their values, the sliders of a 2-d sweep in a bare Bokeh
document (the picture, the window, the hover readout and the pendulum panel as a slider moves),
and the explore command's one-line refusals. In headless Chromium, over a real server: the first
map through the sweep's shared colour scale, a slider moved by the keyboard to the next map in a
zoomed window, hover and click on the selected map, and a link that names a map.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
import yaml
from bokeh.document import Document
from browser import (
    CHROMIUM,
    Outside,
    chromium,
    explorer,
    frame_box,
    model_text,
    open_page,
    screenshot,
    wait_for_draw,
)
from conftest import tiny_config

from pipeline.cli import main
from pipeline.explorer.app import Explorer
from pipeline.explorer.sweep import SweepAxis, open_sweep, parse_choice, pick_map
from pipeline.pictures import Frame, Window, render_frame, shade_times
from pipeline.pictures.sweeps import read_maps, shared_scale
from pipeline.store import saved_job

CORNER = Window((0.5, 2.5), (0.5, 2.5))  # the jobs' named zoom window
TOLERANCE = 3  # per channel, for what the screen compositor may round


def _run(
    folder: Path, name: str, resolution: list[int], sweep: dict | None, metrics: list | None = None
) -> Path:
    config = tiny_config(
        folder / f"{name}.zarr",
        flip={"t_max": 5.0},
        grid={"resolution": resolution, "tile": 16},
        zooms={"corner": {"theta1": list(CORNER.theta1), "theta2": list(CORNER.theta2)}},
    )
    if sweep is not None:
        config["sweep"] = sweep
    if metrics is not None:
        config["metrics"] = metrics
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    assert main(["run", str(path)]) == 0
    return folder / f"{name}.zarr"


@pytest.fixture(scope="module")
def grid_store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 2-d sweep: 2 masses x 3 lengths of the second arm, maps of 32 x 32 cells."""
    sweep = {"physics.mass2": [0.5, 2.0], "physics.length2": [0.5, 1.0, 2.0]}
    return _run(tmp_path_factory.mktemp("grid"), "grid", [32, 32], sweep)


def _shown(explorer: Explorer) -> np.ndarray:
    """The page's picture as RGBA, rows top (high θ2) to bottom, as the screen shows it."""
    image = explorer.source.data["image"][0]
    return np.ascontiguousarray(image).view(np.uint8).reshape(*image.shape, 4)[::-1]


def _map_values(store: Path, **at: float) -> np.ndarray:
    return xr.open_zarr(store).flip_time.sel(**at).values


def test_a_map_is_picked_by_its_values_as_status_labels_it() -> None:
    axis = SweepAxis("mass2", (0.25, 0.793700525984, 2.0))
    assert axis.index("2") == axis.index("2.0") == 2
    # `dpfractal status` prints six significant digits: that label names its map.
    assert axis.index(f"{0.793700525984:g}") == 1 and f"{0.793700525984:g}" == "0.793701"
    for text in ("3", "0.79", "heavy"):
        with pytest.raises(ValueError, match=r"is not a map of the sweep \(its mass2: 0.25, "):
            axis.index(text)
    axes = [axis, SweepAxis("length2", (0.5, 1.0))]
    assert pick_map(axes, parse_choice("mass2=2, length2=1")) == (2, 1)
    assert pick_map(axes, parse_choice("length2=1")) == (0, 1)  # the first mass2
    assert pick_map(axes, {}) == (0, 0)
    with pytest.raises(ValueError, match="'g' is not a parameter of the sweep"):
        pick_map(axes, parse_choice("g=9.81"))
    for text in ("mass2", "mass2=", "mass2=2,,length2=1", "=2"):
        with pytest.raises(ValueError, match="expected PARAMETER=VALUE"):
            parse_choice(text)


def test_moving_a_slider_swaps_the_map_and_keeps_the_window(grid_store: Path) -> None:
    doc = Document()
    page = Explorer(doc, grid_store, 2.0, size=32)
    assert list(page.sliders.sliders) == ["mass2", "length2"]
    assert page.view.index == (0, 0) and "mass2=0.5, length2=0.5: view" in page.state.text
    scale = shared_scale(read_maps(saved_job(grid_store)))
    # The whole map at one pixel per cell: each pixel is its cell's flip time on the scale all
    # maps share (the one `render` draws them on), for each slider position in turn.
    for mass2, length2, move in (
        (0.5, 0.5, None),
        (2.0, 0.5, ("mass2", 1)),
        (2.0, 2.0, ("length2", 2)),
    ):
        if move is not None:
            page.sliders.sliders[move[0]].value = move[1]
        assert page.view.info.job.physics.mass2 == mass2
        assert page.view.info.job.physics.length2 == length2
        expected = shade_times(_map_values(grid_store, mass2=mass2, length2=length2), scale)
        assert np.array_equal(_shown(page), expected[::-1])
        assert f"mass2={mass2:g}, length2={length2:g}: view" in page.state.text
    # Zoomed in, a slider keeps the window, and draws the other map there.
    zoomed = Explorer(Document(), grid_store, 2.0, size=64, start=CORNER)
    sweep = open_sweep(grid_store)
    drawn = []
    for position in (1, 2, 0):
        zoomed.sliders.sliders["length2"].value = position
        assert zoomed.window() == CORNER
        cells, info = sweep.map_at((0, position))
        expected = render_frame([cells], Frame(CORNER, 64, 64), info, scale).rgba
        assert np.array_equal(_shown(zoomed), expected)
        drawn.append(expected)
    # Three different pictures there, or the slider's effect would go unseen.
    assert not any(np.array_equal(drawn[k], drawn[k - 1]) for k in (1, 2))


def test_hover_and_the_pendulum_panel_follow_the_selected_map(grid_store: Path) -> None:
    page = Explorer(Document(), grid_store, 2.0, size=32)
    times = {v: _map_values(grid_store, mass2=0.5, length2=v) for v in (0.5, 1.0, 2.0)}
    rows, cols = np.nonzero(np.isfinite(times[0.5]) & np.isfinite(times[2.0]))
    row, col = rows[len(rows) // 2], cols[len(cols) // 2]  # flips in both maps, differently
    assert times[0.5][row, col] != times[2.0][row, col]
    x, y = (float(page.view.root[d].values[i]) for d, i in (("theta1", col), ("theta2", row)))
    page._describe(x, y)  # as a hover there does
    page._pointer = (x, y)
    page.panel.open(page.view.cell(x, y))
    assert f"flip time = {times[0.5][row, col]:.6g} s" in page.readout.text
    page.sliders.sliders["length2"].value = 2
    # The readout and the open panel now read the map with l2 = 2 m, and swing its arms.
    assert f"flip time = {times[2.0][row, col]:.6g} s" in page.readout.text
    assert page.panel.swing.flip_time == pytest.approx(times[2.0][row, col])
    assert page.panel.swing.lengths == (1.0, 2.0)
    assert page.panel.arms.x_range.end == pytest.approx(1.1 * 3.0)
    assert f"flips at {times[2.0][row, col]:.4g} s" in page.panel.caption.text


def test_explore_refuses_a_map_not_in_the_sweep_in_one_line(
    grid_store: Path, tmp_path: Path, capsys
) -> None:
    single = _run(tmp_path, "single", [16, 16], None)
    for store, options, message in (
        (grid_store, ["--map", "mass2=3"], "--map: mass2=3 is not a map of the sweep (its mass2:"),
        (grid_store, ["--map", "g=1"], "--map: 'g' is not a parameter of the sweep (it sweeps"),
        (grid_store, ["--map", "mass2"], "--map: expected PARAMETER=VALUE"),
        (grid_store, ["--window", "nope"], "no zoom window 'nope' (it has: corner)"),
        (single, ["--map", "mass2=2"], "holds one map, not a sweep"),
    ):
        assert main(["explore", str(store), "--no-browser", *options]) == 2, options
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: ") and message in err[0], err


# In headless Chromium: one 1-d sweep over the second arm's length, one server, one page.
CELLS = 96  # each map's cells along each axis, and the map's frame on the page (px)
LENGTHS = (0.5, 1.0, 2.0)
browser_only = pytest.mark.skipif(
    not CHROMIUM.exists(), reason="needs Debian's chromium (.ci/run installs it with apt-get)"
)


@pytest.fixture(scope="module")
def strip_store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("strip")
    return _run(folder, "strip", [CELLS, CELLS], {"physics.length2": list(LENGTHS)})


@pytest.fixture(scope="module")
def session(strip_store: Path, tmp_path_factory: pytest.TempPathFactory):
    """(page, outside requests, screenshot folder, url) of one explorer over the strip; it is
    started without --no-compute: over a sweep, explore serves the stored maps alone."""
    shots = tmp_path_factory.mktemp("screenshots")
    outside = Outside()
    with chromium() as browser, explorer(strip_store, "--size", str(CELLS)) as url:
        page = open_page(browser, url, outside)
        wait_for_draw(page, None, "view")
        yield page, outside, shots, url


def _ranges(page) -> list[float]:
    return page.evaluate(
        "() => { const p = Bokeh.documents[0].get_model_by_name('map');"
        " return [p.x_range.start, p.x_range.end, p.y_range.start, p.y_range.end]; }"
    )


def _close(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.all(np.abs(a.astype(int) - b.astype(int)) <= TOLERANCE, axis=-1)


def _on_screen(page, expected: np.ndarray, path: Path) -> np.ndarray:
    """The map's frame on the page where it best fits `expected` (RGB rows top down), within
    2 px of the frame Bokeh reports (a border line may cover an edge row)."""
    image = screenshot(page, path)
    left, top, width, height = frame_box(page)
    crops = [
        image[top + dy : top + dy + height, left + dx : left + dx + width]
        for dy in range(-2, 3)
        for dx in range(-2, 3)
    ]
    return max(crops, key=lambda crop: np.mean(_close(crop, expected)))


def _render(store: Path, position: int, window: Window) -> np.ndarray:
    cells, info = open_sweep(store).map_at((position,))
    scale = shared_scale(read_maps(saved_job(store)))
    return render_frame([cells], Frame(window, CELLS, CELLS), info, scale).rgba[..., :3]


def _slide(page, key: str, state: str, label: str) -> str:
    """Press `key` on the slider's handle (as a person moving it does) and wait for the map."""
    page.locator(".noUi-handle").first.press(key)
    return wait_for_draw(page, state, f"{label}: view")


@browser_only
def test_the_page_shows_the_first_map_through_the_sweeps_colour_scale(
    session, strip_store: Path
) -> None:
    page, outside, shots, _url = session
    assert page.locator(".bk-slider-title").first.inner_text().replace("\n", " ") == (
        "length2: 0.5"
    )
    scale = shared_scale(read_maps(saved_job(strip_store)))
    # One pixel per cell: each is its cell's flip time on the scale the sweep's maps share.
    expected = shade_times(_map_values(strip_store, length2=0.5), scale)[::-1, :, :3]
    shown = _on_screen(page, expected, shots / "1-first-map.png")
    assert np.mean(_close(shown, expected)) > 0.97
    assert len({tuple(colour) for colour in shown.reshape(-1, 3)}) >= 8
    # No live detail over a sweep: the plot stays on the stored map.
    bounds = page.evaluate("() => Bokeh.documents[0].get_model_by_name('map').x_range.bounds")
    assert bounds == pytest.approx([-math.pi, math.pi])
    assert outside.urls == []


@browser_only
def test_a_moved_slider_shows_the_next_map_in_the_same_window(session, strip_store: Path) -> None:
    page, outside, shots, _url = session
    state = model_text(page, "state")
    page.get_by_role("button", name="corner").click()
    state = wait_for_draw(page, state, "2 × 2 rad")
    window = _ranges(page)
    assert window == pytest.approx([*CORNER.theta1, *CORNER.theta2])
    state = _slide(page, "ArrowRight", state, "length2=1")
    assert _ranges(page) == window  # the window, to the last bit
    assert "length2: 1" in page.locator(".bk-slider-title").first.inner_text().replace("\n", " ")
    here, before = _render(strip_store, 1, CORNER), _render(strip_store, 0, CORNER)
    shown = _on_screen(page, here, shots / "2-next-map.png")
    assert np.mean(_close(shown, here)) > 0.97
    differ = ~_close(here, before)
    assert differ.mean() > 0.1, "the two maps look alike in this window"
    assert np.mean(_close(shown, before)[differ]) < 0.03  # not the first map's colours
    assert "length2=1" in page.url and "theta1=" in page.url
    assert outside.urls == []


@browser_only
def test_hover_and_the_pendulum_follow_the_slider(session, strip_store: Path) -> None:
    page, outside, shots, _url = session
    times = {v: _map_values(strip_store, length2=v) for v in (1.0, 2.0)}
    root = open_sweep(strip_store).cells((0,))
    theta1, theta2 = root["theta1"].values, root["theta2"].values
    inside = np.outer(
        (theta2 > CORNER.theta2[0] + 0.1) & (theta2 < CORNER.theta2[1] - 0.1),
        (theta1 > CORNER.theta1[0] + 0.1) & (theta1 < CORNER.theta1[1] - 0.1),
    )
    both = inside & np.isfinite(times[1.0]) & np.isfinite(times[2.0])
    both &= ~np.isclose(times[1.0], times[2.0], rtol=0, atol=0.01)
    row, col = (int(i[0]) for i in np.nonzero(both))
    left, top, width, height = frame_box(page)
    a, b, c, d = _ranges(page)
    x = left + (theta1[col] - a) / (b - a) * width
    y = top + (d - theta2[row]) / (d - c) * height
    page.mouse.move(x - 3, y - 3)
    page.mouse.move(x, y, steps=3)
    page.wait_for_function(
        "(t) => Bokeh.documents[0].get_model_by_name('readout').text.includes(t)",
        arg=f"flip time = {float(times[1.0][row, col]):.6g} s",
    )
    page.mouse.click(x, y)
    page.wait_for_function(
        "(t) => Bokeh.documents[0].get_model_by_name('pendulum-caption').text.includes(t)",
        arg=f"flips at {float(times[1.0][row, col]):.4g} s",
    )
    _slide(page, "ArrowRight", model_text(page, "state"), "length2=2")
    # The cell under the pointer, and the open panel, now of the map with l2 = 2 m.
    page.wait_for_function(
        "(t) => Bokeh.documents[0].get_model_by_name('readout').text.includes(t)",
        arg=f"flip time = {float(times[2.0][row, col]):.6g} s",
    )
    caption = model_text(page, "pendulum-caption")
    assert f"flips at {float(times[2.0][row, col]):.4g} s" in caption
    reach = page.evaluate("() => Bokeh.documents[0].get_model_by_name('arms').x_range.end")
    assert reach == pytest.approx(1.1 * (1.0 + 2.0))
    screenshot(page, shots / "3-hover-and-panel.png")
    assert outside.urls == []


@browser_only
def test_a_link_opens_the_map_and_window_it_names(session, strip_store: Path) -> None:
    page, outside, shots, url = session
    window = Window((-1.5, 0.5), (-2.0, 0.0))
    (a, b), (c, d) = window.theta1, window.theta2
    other = page.context.browser.new_page(viewport={"width": 1300, "height": 1200})
    other.route("**/*", outside.route)
    for length2, position in (("2", 2), ("3", 0)):  # a value no map has: the first map
        other.goto(f"{url}?length2={length2}&theta1={a},{b}&theta2={c},{d}")
        label = f"length2={LENGTHS[position]:g}"
        wait_for_draw(other, None, f"{label}: view")
        assert _ranges(other) == [a, b, c, d]
        expected = _render(strip_store, position, window)
        shown = _on_screen(other, expected, shots / f"4-link-{length2}.png")
        assert np.mean(_close(shown, expected)) > 0.97
    other.close()
    assert outside.urls == []


def test_a_sweeps_other_layers_are_drawn_on_one_span_across_its_maps(tmp_path: Path) -> None:
    store = _run(tmp_path, "chaos", [16, 16], {"physics.mass2": [0.5, 2.0]}, ["flip_time", "megno"])
    page = Explorer(Document(), store, 2.0, size=16)
    megno = xr.open_zarr(store).megno.values
    finite = megno[np.isfinite(megno)]
    # One span for both maps (each map's own would differ): a colour is one MEGNO in both.
    (layer,) = [layer for layer in page.view.layers if layer.name == "megno"]
    assert layer.span == pytest.approx((finite.min(), finite.max()))
    own = [m[np.isfinite(m)] for m in megno]
    assert (own[0].min(), own[0].max()) != (own[1].min(), own[1].max())
    page.layer.value = "megno"
    first = _shown(page).copy()
    page.sliders.sliders["mass2"].value = 1
    assert page.view.layer("megno").span == layer.span and not np.array_equal(first, _shown(page))
