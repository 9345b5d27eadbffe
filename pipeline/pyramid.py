"""A multiscale pyramid inside the store, and an XYZ PNG tile tree for web map viewers.

Level 0 is the root's own arrays; level k (a group named "k") holds `flip_time` and `status`
on a grid of ceil(n / 2**k) cells over the same extent. Each level cell takes the plurality
class of the level-0 cells under it (not computed, no flip, flipped; ties in that order) and,
when flipped, the geometric mean flip time of its flipping cells: the same rule as a render, so
a render made from a level looks like one made from level 0. Levels are computed from level 0
directly, not from each other, so no level compounds another's rounding.
"""

from __future__ import annotations

import logging
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr
import zarr

from pipeline.colours import FLIPPED, NO_FLIP, PENDING, ColourScale
from pipeline.render import (
    Frame,
    MapInfo,
    Window,
    aggregate_map,
    open_map,
    preload,
    read_map_info,
    render_frame,
    write_png,
)
from pipeline.store import last_advanced

log = logging.getLogger(__name__)

TILE_PX = 256
MULTISCALES_VERSION = "0.1"
# Level status codes: the pixel classes mapped onto the store's own codes (no island code: a
# level cell is a block, and "no flip by t_max" covers the island too).
_LEVEL_STATUS = {PENDING: 0, FLIPPED: 1, NO_FLIP: 2}


@dataclass(frozen=True)
class XYZTile:
    """Tile x (left to right), y (top, high θ2, to bottom) at zoom z, and its window (rad)."""

    z: int
    x: int
    y: int
    window: Window


def plan_levels(shape: tuple[int, int], tile: int = TILE_PX) -> list[tuple[int, int]]:
    """Shapes (rows, columns) of levels 1, 2, ...: halved (rounding up) until one tile holds it."""
    shapes = []
    rows, cols = shape
    while max(rows, cols) > tile:
        rows, cols = math.ceil(rows / 2), math.ceil(cols / 2)
        shapes.append((rows, cols))
    return shapes


def max_zoom(shape: tuple[int, int], tile: int = TILE_PX) -> int:
    """The zoom at which one tile pixel is at most one cell."""
    return max(0, math.ceil(math.log2(max(shape) / tile)))


def plan_tiles(extent: Window, zoom: int) -> list[XYZTile]:
    """All 4**zoom tiles of one zoom level over the map's extent."""
    (a, b), (c, d) = extent.theta1, extent.theta2
    n = 2**zoom
    w1, w2 = (b - a) / n, (d - c) / n
    return [
        XYZTile(zoom, x, y, Window((a + x * w1, a + (x + 1) * w1), (d - (y + 1) * w2, d - y * w2)))
        for x in range(n)
        for y in range(n)
    ]


def _level_dataset(root: xr.Dataset, info: MapInfo, shape: tuple[int, int]) -> xr.Dataset:
    rows, cols = shape
    frame = Frame(info.extent, width=cols, height=rows)
    # The log scheme's colour coordinate is log10 t: its mean is the log of the geometric mean.
    scale = info.colour_scale("log")
    classes, u = aggregate_map(root["flip_time"], frame, scale)
    flip_time = np.where(classes == FLIPPED, np.power(10.0, u), np.inf).astype(np.float32)
    flip_time[classes == PENDING] = np.nan
    status = np.zeros(classes.shape, dtype=np.uint8)
    for pixel_class, code in _LEVEL_STATUS.items():
        status[classes == pixel_class] = code
    theta1, theta2 = frame.pixel_centres()
    dims = ("theta2", "theta1")
    return xr.Dataset(
        {
            "flip_time": (dims, flip_time, {"units": "s", "long_name": "first flip time"}),
            "status": (dims, status, {"long_name": "0 pending, 1 flipped, 2 no flip by t_max"}),
        },
        coords={
            "theta1": ("theta1", theta1, {"units": "rad"}),
            "theta2": ("theta2", theta2, {"units": "rad"}),
        },
    )


def write_pyramid(
    path: str | Path, tile: int = TILE_PX, progress: Callable[[int], None] | None = None
) -> int:
    """Write levels 1, 2, ... into the store and the multiscales metadata; returns the count.

    Levels halve until one `tile` (cells) holds the whole level.
    """
    path = Path(path)
    root = open_map(path)
    # When the map last changed: a render ignores a pyramid older than its map.
    advanced = last_advanced(path)
    info = read_map_info(root)
    shapes = plan_levels(info.shape, tile)
    datasets = [{"path": ".", "level": 0, "shape": list(info.shape)}]
    for level, shape in enumerate(shapes, start=1):
        level_ds = _level_dataset(root, info, shape)
        chunks = {"theta2": min(TILE_PX, shape[0]), "theta1": min(TILE_PX, shape[1])}
        level_ds.chunk(chunks).to_zarr(
            path, group=str(level), mode="w", zarr_format=3, consolidated=False
        )
        datasets.append({"path": str(level), "level": level, "shape": list(shape)})
        log.info("pyramid level %d: %d x %d cells", level, shape[1], shape[0])
        if progress is not None:
            progress(level)
    group = zarr.open_group(path, mode="r+")
    group.attrs["multiscales"] = [
        {
            "version": MULTISCALES_VERSION,
            "name": "flip_time",
            "type": "reduce",
            "method": "plurality class per block; geometric mean flip time of its flipping cells",
            "axes": [
                {"name": "theta2", "type": "space", "unit": "radian"},
                {"name": "theta1", "type": "space", "unit": "radian"},
            ],
            "datasets": datasets,
            "map_last_advanced": None if advanced is None else advanced.isoformat(),
        }
    ]
    with warnings.catch_warnings():
        # zarr warns that consolidated metadata is not yet in the v3 spec; the store is
        # consolidated (store.py does so), so it must be again to show the new groups.
        warnings.filterwarnings("ignore", message="Consolidated metadata", category=UserWarning)
        zarr.consolidate_metadata(path)
    return len(shapes)


def open_levels(path: str | Path) -> list[xr.Dataset]:
    """The store's pyramid, level 0 (the root) first.

    Only the root when no pyramid was written, or when the map gained tiles since (a warning).
    """
    root = open_map(path)
    (multiscales,) = root.attrs.get("multiscales") or [{}]
    if not multiscales:
        return [root]
    advanced = last_advanced(path)
    if advanced is not None and multiscales.get("map_last_advanced") != advanced.isoformat():
        log.warning(
            "%s: the pyramid predates the map's last tiles; rerun `dpfractal pyramid`", path
        )
        return [root]
    levels = [root]
    for entry in multiscales.get("datasets", [])[1:]:
        levels.append(xr.open_zarr(path, group=entry["path"], consolidated=None))
    return levels


def write_tiles(
    levels: list[xr.Dataset],
    info: MapInfo,
    scale: ColourScale,
    out: str | Path,
    island: bool = False,
    zoom: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> int:
    """Write the XYZ tree `{z}/{x}/{y}.png` (256 px) for zooms 0..zoom; returns the tile count."""
    out = Path(out)
    zoom = max_zoom(info.shape) if zoom is None else zoom
    tiles = [tile for z in range(zoom + 1) for tile in plan_tiles(info.extent, z)]
    frames = [Frame(tile.window, TILE_PX, TILE_PX) for tile in tiles]
    # Each level is read from the store once, not once per tile.
    levels = preload(levels, frames)
    for count, (tile, frame) in enumerate(zip(tiles, frames, strict=True), start=1):
        picture = render_frame(levels, frame, info, scale, island=island)
        write_png(picture.rgba, out / str(tile.z) / str(tile.x) / f"{tile.y}.png")
        if progress is not None:
            progress(count)
    write_viewer(out, zoom)
    return len(tiles)


_VIEWER = """<!doctype html>
<html><head><meta charset="utf-8"><title>dpfractal tiles</title>
<link rel="stylesheet" href="https://unpkg.com/leaflet@1.9.4/dist/leaflet.css">
<script src="https://unpkg.com/leaflet@1.9.4/dist/leaflet.js"></script>
<style>html, body, #map {{ height: 100%; margin: 0; background: #000; }}</style>
</head><body><div id="map"></div><script>
// The map is one 256-unit square in Leaflet's flat CRS (no geography): theta1 across, theta2 up.
const map = L.map("map", {{ crs: L.CRS.Simple, minZoom: 0, maxZoom: {max_zoom} + 3 }});
L.tileLayer("{{z}}/{{x}}/{{y}}.png", {{
  tileSize: 256, maxNativeZoom: {max_zoom}, noWrap: true, bounds: [[-256, 0], [0, 256]],
}}).addTo(map);
map.fitBounds([[-256, 0], [0, 256]]);
</script></body></html>
"""


def write_viewer(out: str | Path, zoom: int) -> Path:
    """A one-page Leaflet viewer (loads Leaflet from unpkg) beside the tile tree."""
    path = Path(out) / "index.html"
    path.write_text(_VIEWER.format(max_zoom=zoom))
    return path
