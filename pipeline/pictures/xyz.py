"""An XYZ PNG tile tree ({z}/{x}/{y}.png, 256 px) of a stored map, and a page to view it."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import xarray as xr

from pipeline.pictures.colours import ColourScale
from pipeline.pictures.geometry import Frame, Window
from pipeline.pictures.images import write_png
from pipeline.pictures.maps import MapInfo
from pipeline.pictures.pyramid import TILE_PX
from pipeline.pictures.raster import preload, render_frame

__all__ = ["XYZTile", "max_zoom", "plan_xyz_tiles", "write_tiles", "write_viewer"]


@dataclass(frozen=True)
class XYZTile:
    """Tile x (left to right), y (top, high θ2, to bottom) at zoom z, and its window (rad)."""

    z: int
    x: int
    y: int
    window: Window


def max_zoom(shape: tuple[int, int], tile: int = TILE_PX) -> int:
    """The zoom at which one tile pixel is at most one cell."""
    return max(0, math.ceil(math.log2(max(shape) / tile)))


def plan_xyz_tiles(extent: Window, zoom: int) -> list[XYZTile]:
    """All 4**zoom tiles of one zoom level over the map's extent."""
    (a, b), (c, d) = extent.theta1, extent.theta2
    n = 2**zoom
    w1, w2 = (b - a) / n, (d - c) / n
    return [
        XYZTile(zoom, x, y, Window((a + x * w1, a + (x + 1) * w1), (d - (y + 1) * w2, d - y * w2)))
        for x in range(n)
        for y in range(n)
    ]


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
    tiles = [tile for z in range(zoom + 1) for tile in plan_xyz_tiles(info.extent, z)]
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
