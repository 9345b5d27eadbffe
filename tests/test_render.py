"""Renders of a real store (computed by the pipeline on a tiny grid), decoded and checked."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import zarr
from PIL import Image

import kernels
from pipeline.compute import run_job
from pipeline.config import load_job
from pipeline.pictures import (
    Frame,
    Window,
    cells_window,
    fit_size,
    open_map,
    read_map_info,
    render_frame,
    window_cells,
    write_legend,
    write_png,
)
from pipeline.pictures.colours import NO_FLIP_RGBA, PENDING_RGBA, ColourScale, shade_times
from pipeline.pictures.raster import ISLAND_RGBA
from pipeline.store import StoreError

BUD = {"theta1": [1.1, 2.2], "theta2": [0.8, 1.7]}


def compute_store(path: Path, n: int = 48, t_max: float = 8.0) -> Path:
    """A real store: the seed's physics on n x n cells, computed in-process."""
    job = load_job(
        {
            "physics": {"model": "point", "g": 9.81, "length": 1.0, "mass": 1.0},
            "flip": {"pendulum": "second", "angle": "pi", "t_max": t_max},
            "grid": {"theta1": ["-pi", "pi"], "theta2": ["-pi", "pi"], "resolution": [n, n]},
            "store": str(path),
            "cluster": {"workers": 0},
            "zooms": {"bud": BUD},
        }
    )
    run_job(job)
    return job.store


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return compute_store(tmp_path_factory.mktemp("render") / "map.zarr")


@pytest.fixture
def partial_store(store: Path, tmp_path: Path) -> Path:
    """The map with its bottom 12 rows (low θ2) marked not computed yet."""
    path = tmp_path / "partial.zarr"
    shutil.copytree(store, path)
    group = zarr.open_group(path, mode="r+")
    group["flip_time"][:12] = np.nan
    group["status"][:12] = 0
    return path


def native(dataset, window=None) -> Frame:
    cells = dataset if window is None else window_cells(dataset, window)
    return Frame(cells_window(cells), *fit_size(cells["flip_time"].shape, None))


def test_native_render_is_the_store_shaded_cell_by_cell(store: Path) -> None:
    dataset = open_map(store)
    info = read_map_info(dataset)
    scale = info.colour_scale()
    picture = render_frame([dataset], native(dataset), info, scale)
    expected = shade_times(dataset["flip_time"].values, scale)[::-1]  # top row = high θ2
    assert np.array_equal(picture.rgba, expected)


def test_png_decodes_to_the_size_asked_for(store: Path, tmp_path: Path) -> None:
    dataset = open_map(store)
    info = read_map_info(dataset)
    picture = render_frame([dataset], Frame(info.extent, 20, 20), info, info.colour_scale())
    path = write_png(picture.rgba, tmp_path / "map.png")
    with Image.open(path) as image:
        assert image.size == (20, 20)
        assert np.array_equal(np.asarray(image.convert("RGBA")), picture.rgba)


def test_island_pixels_are_black_at_every_size(store: Path) -> None:
    dataset = open_map(store)
    info = read_map_info(dataset)
    for width in (48, 24, 17):
        frame = Frame(info.extent, width, width)
        rgba = render_frame([dataset], frame, info, info.colour_scale()).rgba[::-1]
        # Pixels wholly inside the island: all four corners are inside.
        edges = np.linspace(-np.pi, np.pi, width + 1)
        corner = kernels.island_margin(edges[None, :], edges[:, None], info.physics) > 0
        inside = corner[:-1, :-1] & corner[1:, :-1] & corner[:-1, 1:] & corner[1:, 1:]
        assert inside.sum() > 0.2 * width**2
        assert np.all(rgba[inside] == NO_FLIP_RGBA)


def test_colour_follows_flip_time_along_the_palette(store: Path) -> None:
    dataset = open_map(store)
    info = read_map_info(dataset)
    scale = info.colour_scale()
    rgba = render_frame([dataset], native(dataset), info, scale).rgba[::-1]
    t = dataset["flip_time"].values
    flipped = np.isfinite(t)
    lookup = {tuple(c): i for i, c in enumerate(scale.palette())}
    index = np.array([lookup[tuple(c)] for c in rgba[flipped][:, :3]])
    order = np.argsort(t[flipped], kind="stable")
    assert np.all(np.diff(index[order]) >= 0)
    assert index.max() - index.min() > 100  # the map uses much of the palette


def test_halving_colours_each_pixel_by_the_geometric_mean_of_its_block(store: Path) -> None:
    dataset = open_map(store)
    info = read_map_info(dataset)
    scale = info.colour_scale()
    rgba = render_frame([dataset], Frame(info.extent, 24, 24), info, scale).rgba[::-1]
    blocks = dataset["flip_time"].values.reshape(24, 2, 24, 2).transpose(0, 2, 1, 3)
    blocks = blocks.reshape(24, 24, 4)
    finite = np.isfinite(blocks)
    with np.errstate(divide="ignore", invalid="ignore"):
        mean_log = np.nansum(np.where(finite, np.log10(blocks), 0), -1) / finite.sum(-1)
    flipped = finite.sum(-1) > 2  # a strict majority flips
    expected_index = scale.index(mean_log[flipped])
    lookup = {tuple(c): i for i, c in enumerate(scale.palette())}
    index = np.array([lookup[tuple(c)] for c in rgba[flipped][:, :3]])
    # float32 means may land one palette step apart from float64 ones at a bin edge.
    assert np.abs(index - expected_index).max() <= 1
    assert np.all(rgba[finite.sum(-1) <= 2] == NO_FLIP_RGBA)


def test_zoom_render_equals_the_window_selected_from_the_store(store: Path) -> None:
    dataset = open_map(store)
    info = read_map_info(dataset)
    scale = info.colour_scale("heyl")
    window = info.zooms["bud"]
    assert window == Window(tuple(BUD["theta1"]), tuple(BUD["theta2"]))
    picture = render_frame([dataset], native(dataset, window), info, scale)
    selected = dataset["flip_time"].sel(theta1=slice(1.1, 2.2), theta2=slice(0.8, 1.7))
    assert picture.rgba.shape[:2] == selected.shape
    assert np.array_equal(picture.rgba, shade_times(selected.values, scale)[::-1])


def test_island_overlay_traces_the_boundary_just_inside_it(store: Path) -> None:
    dataset = open_map(store)
    info = read_map_info(dataset)
    frame = Frame(info.extent, 96, 96)
    rgba = render_frame([dataset], frame, info, info.colour_scale(), island=True).rgba[::-1]
    theta1, theta2 = frame.pixel_centres()
    inside = kernels.island_margin(theta1[None, :], theta2[:, None], info.physics) > 0
    line = np.all(rgba == ISLAND_RGBA, axis=-1)
    assert line.sum() > 1.5 * 96  # two arcs from the bottom of the map to its top
    assert np.all(inside[line])
    # Every line pixel has a neighbour outside the island.
    padded = np.pad(inside, 1, constant_values=True)
    outside_neighbour = ~(
        padded[:-2, 1:-1] & padded[2:, 1:-1] & padded[1:-1, :-2] & padded[1:-1, 2:]
    )
    assert np.all(outside_neighbour[line])


def test_pending_cells_are_grey_and_counted(partial_store: Path) -> None:
    dataset = open_map(partial_store)
    info = read_map_info(dataset)
    picture = render_frame([dataset], native(dataset), info, info.colour_scale())
    grey = np.all(picture.rgba[::-1] == PENDING_RGBA, axis=-1)
    assert np.array_equal(grey, np.isnan(dataset["flip_time"].values))
    assert picture.pending_pixels == pytest.approx(12 / 48)


def test_fit_size_keeps_the_aspect_ratio() -> None:
    assert fit_size((100, 200), 50) == (50, 25)
    assert fit_size((300, 100), 60) == (20, 60)
    assert fit_size((3, 4), None) == (4, 3)


def test_missing_or_foreign_folders_are_store_errors(tmp_path: Path) -> None:
    with pytest.raises(StoreError, match="no such store"):
        open_map(tmp_path / "absent.zarr")
    (tmp_path / "empty.zarr").mkdir()
    with pytest.raises(StoreError, match="not a zarr store|no flip_time"):
        open_map(tmp_path / "empty.zarr")


@pytest.mark.parametrize("scheme", ["log", "linear", "heyl"])
def test_legend_is_a_png_with_axes(tmp_path: Path, scheme: str) -> None:
    scale = ColourScale(scheme=scheme, span=(0.32, 25.0), time_unit=0.32)
    path = write_legend(scale, 25.0, tmp_path / "legend.png")
    with Image.open(path) as image:
        width, height = image.size
        pixels = np.asarray(image.convert("RGB"))
    assert width > 300 and height > 100
    assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 4  # bar, text and swatches
