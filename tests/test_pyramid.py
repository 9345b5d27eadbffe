"""The multiscale pyramid in the store and the XYZ tile tree."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
import zarr
from hypothesis import given
from hypothesis import strategies as st
from PIL import Image

from pipeline.compute import run_job
from pipeline.config import load_job
from pipeline.pictures import (
    Frame,
    Window,
    max_zoom,
    open_levels,
    open_map,
    plan_levels,
    plan_xyz_tiles,
    read_map_info,
    render_frame,
    write_pyramid,
    write_tiles,
)


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    job = load_job(
        {
            "physics": {"model": "point"},
            "flip": {"t_max": 6.0},
            "grid": {"theta1": ["-pi", "pi"], "theta2": ["-pi", "pi"], "resolution": [64, 64]},
            "store": str(tmp_path_factory.mktemp("pyramid") / "map.zarr"),
            "cluster": {"workers": 0},
        }
    )
    run_job(job)
    write_pyramid(job.store, tile=16)
    return job.store


@given(rows=st.integers(1, 5000), cols=st.integers(1, 5000), tile=st.integers(1, 512))
def test_levels_halve_rounding_up_until_one_tile_holds_the_map(
    rows: int, cols: int, tile: int
) -> None:
    shapes = plan_levels((rows, cols), tile)
    previous = (rows, cols)
    for shape in shapes:
        assert shape == (math.ceil(previous[0] / 2), math.ceil(previous[1] / 2))
        assert max(previous) > tile  # a level is only made while the last did not fit
        previous = shape
    assert max(previous) <= tile


@given(zoom=st.integers(0, 4))
def test_tiles_of_a_zoom_cover_the_extent_without_overlap(zoom: int) -> None:
    tiles = plan_xyz_tiles(Window((-np.pi, np.pi), (-np.pi, np.pi)), zoom)
    assert len(tiles) == 4**zoom
    area = sum(
        (t.window.theta1[1] - t.window.theta1[0]) * (t.window.theta2[1] - t.window.theta2[0])
        for t in tiles
    )
    assert area == pytest.approx((2 * np.pi) ** 2)
    top_left = next(t for t in tiles if t.x == 0 and t.y == 0)
    assert top_left.window.theta1[0] == -np.pi and top_left.window.theta2[1] == np.pi


def test_levels_are_groups_readable_with_xarray_and_described(store: Path) -> None:
    root = xr.open_zarr(store)
    (multiscales,) = root.attrs["multiscales"]
    paths = [d["path"] for d in multiscales["datasets"]]
    assert paths == [".", "1", "2"]
    for entry in multiscales["datasets"][1:]:
        level = xr.open_zarr(store, group=entry["path"])
        assert level["flip_time"].dims == ("theta2", "theta1")
        assert list(level["flip_time"].shape) == entry["shape"]
        assert level["flip_time"].dtype == np.float32
    assert [d["shape"] for d in multiscales["datasets"]] == [[64, 64], [32, 32], [16, 16]]
    assert "flip_time" in root and "1" not in root  # the root's own arrays stay as they were


def test_level_cells_take_the_plurality_and_geometric_mean_of_their_block(store: Path) -> None:
    flip_time = open_map(store)["flip_time"].values
    level = xr.open_zarr(store, group="1")["flip_time"].values
    blocks = flip_time.reshape(32, 2, 32, 2).transpose(0, 2, 1, 3).reshape(32, 32, 4)
    finite = np.isfinite(blocks)
    flipped = finite.sum(-1) > 2
    assert np.all(np.isinf(level[finite.sum(-1) <= 2]))
    logs = np.where(finite, np.log10(np.where(finite, blocks, 1.0)), 0.0)
    geometric = 10 ** (logs.sum(-1) / np.maximum(finite.sum(-1), 1))
    np.testing.assert_allclose(level[flipped], geometric[flipped], rtol=1e-5)


def test_coarse_renders_from_a_level_match_renders_from_level_0(store: Path) -> None:
    levels = open_levels(store)
    info = read_map_info(levels[0])
    frame = Frame(info.extent, 32, 32)
    scale = info.colour_scale()
    from_level = render_frame(levels, frame, info, scale).rgba
    from_root = render_frame(levels[:1], frame, info, scale).rgba
    # Identical but where float32 rounding of a level's mean moves a pixel one palette step.
    assert np.mean(np.all(from_level == from_root, axis=-1)) > 0.97


def test_xyz_tiles_are_256_px_pngs_in_z_x_y_folders(store: Path, tmp_path: Path) -> None:
    levels = open_levels(store)
    info = read_map_info(levels[0])
    assert max_zoom(info.shape) == 0  # 64 cells fit one 256 px tile
    count = write_tiles(levels, info, info.colour_scale(), tmp_path, zoom=2)
    assert count == 1 + 4 + 16
    files = sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*.png"))
    assert len(files) == 21 and "2/3/3.png" in files and "0/0/0.png" in files
    assert "const MAX_ZOOM = 2," in (tmp_path / "index.html").read_text()
    with Image.open(tmp_path / "0" / "0" / "0.png") as image:
        assert image.size == (256, 256)
        whole = np.asarray(image.convert("RGBA"))
    # Tile (z=1, x=0, y=0) is the top-left quarter of the map: high θ2, low θ1.
    with Image.open(tmp_path / "1" / "0" / "0.png") as image:
        quarter = np.asarray(image.convert("RGBA"))
    np.testing.assert_array_equal(quarter[::2, ::2], whole[:128, :128])


def test_a_pyramid_older_than_its_map_is_not_used(store: Path, tmp_path: Path) -> None:
    copy = tmp_path / "map.zarr"
    shutil.copytree(store, copy)
    assert len(open_levels(copy)) == 3
    status = zarr.open_array(copy / "status", mode="r+")
    status[:16, :16] = status[:16, :16]  # the pipeline finishing (or redoing) a tile
    assert len(open_levels(copy)) == 1
    write_pyramid(copy, tile=16)
    assert len(open_levels(copy)) == 3


def test_every_level_is_checksummed(store: Path) -> None:
    import zarr

    from pipeline.store.layout import is_checksummed

    levels = [entry["path"] for entry in zarr.open_group(store).attrs["multiscales"][0]["datasets"]]
    assert levels == [".", "1", "2"]
    for level in levels[1:]:
        group = zarr.open_group(store, path=level, mode="r")
        for name in ("flip_time", "status", "theta1", "theta2"):
            assert is_checksummed(group[name]), f"level {level}: {name}"


def test_an_ome_zarr_reader_opens_every_level_onto_the_stored_cell_centres(store: Path) -> None:
    from ome_zarr.io import parse_url
    from ome_zarr.reader import Reader

    (image, *_) = Reader(parse_url(str(store)))()
    assert [axis["name"] for axis in image.metadata["axes"]] == ["theta2", "theta1"]
    levels = open_levels(store)
    assert len(image.data) == len(levels) == 3
    for data, transforms, level in zip(
        image.data, image.metadata["coordinateTransformations"], levels, strict=True
    ):
        np.testing.assert_array_equal(np.asarray(data), level["flip_time"].values)
        (scale,) = [t["scale"] for t in transforms if t["type"] == "scale"]
        (translation,) = [t["translation"] for t in transforms if t["type"] == "translation"]
        for axis, name in enumerate(("theta2", "theta1")):
            index = np.arange(level.sizes[name])
            np.testing.assert_allclose(
                translation[axis] + scale[axis] * index, level[name].values, rtol=0, atol=1e-12
            )


def test_the_ome_attributes_follow_ome_zarr_0_5_with_dimension_names_and_a_window(
    store: Path,
) -> None:
    group = zarr.open_group(store, mode="r")
    ome = group.attrs["ome"]
    assert ome["version"] == "0.5" and "version" not in ome["multiscales"][0]  # 0.5 moved it
    (multiscale,) = ome["multiscales"]
    assert [(a["name"], a["type"]) for a in multiscale["axes"]] == [
        ("theta2", "space"),
        ("theta1", "space"),
    ]
    paths = [d["path"] for d in multiscale["datasets"]]
    assert paths == ["flip_time", "1/flip_time", "2/flip_time"]
    scales = []
    for dataset in multiscale["datasets"]:
        kinds = [t["type"] for t in dataset["coordinateTransformations"]]
        assert kinds == ["scale", "translation"]  # 0.5: exactly one scale, then a translation
        scales.append(dataset["coordinateTransformations"][0]["scale"])
        assert group[dataset["path"]].metadata.dimension_names == ("theta2", "theta1")
    assert scales[1] == pytest.approx([2 * s for s in scales[0]])  # each level halves the cells
    (channel,) = ome["omero"]["channels"]
    t_max = read_map_info(open_map(store)).t_max
    assert channel["window"]["end"] == channel["window"]["max"] == t_max
    assert 0 < channel["window"]["start"] < t_max
    # dpfractal's own description stays beside it, for open_levels and older readers
    assert [d["path"] for d in group.attrs["multiscales"][0]["datasets"]] == [".", "1", "2"]
