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
<style>html, body { height: 100%; margin: 0; background: #000; overflow: hidden; }
canvas { display: block; cursor: grab; }</style>
</head><body><canvas id="map"></canvas><script>
// A viewer of the tile tree beside this page, self-contained: no library, nothing from the
// network, so it works offline and from file://. The map is the unit square (theta1 across,
// theta2 up); zoom z holds 2^z x 2^z tiles {z}/{x}/{y}.png of 256 px, y counted from the top.
// Drag to pan, wheel to zoom; the finest zoom that has tiles is magnified beyond it.
const MAX_ZOOM = @MAX_ZOOM@, TILE = 256;
const canvas = document.getElementById("map"), ctx = canvas.getContext("2d");
const tiles = new Map();
let scale = 0, cx = 0.5, cy = 0.5;  // px per map unit; the map point at the canvas centre
function tile(z, x, y) {
  const key = `${z}/${x}/${y}`;
  let img = tiles.get(key);
  if (!img) { img = new Image(); img.onload = draw; img.src = `${key}.png`; tiles.set(key, img); }
  return img;
}
function draw() {
  ctx.imageSmoothingEnabled = false;
  ctx.fillStyle = "#000";
  ctx.fillRect(0, 0, canvas.width, canvas.height);
  const z = Math.max(0, Math.min(MAX_ZOOM, Math.ceil(Math.log2(scale / TILE))));
  const n = 2 ** z, size = scale / n;
  const left = canvas.width / 2 - cx * scale, top = canvas.height / 2 - cy * scale;
  const x0 = Math.max(0, Math.floor(-left / size));
  const x1 = Math.min(n, Math.ceil((canvas.width - left) / size));
  const y0 = Math.max(0, Math.floor(-top / size));
  const y1 = Math.min(n, Math.ceil((canvas.height - top) / size));
  for (let x = x0; x < x1; x++) {
    for (let y = y0; y < y1; y++) {
      const img = tile(z, x, y);
      if (img.complete && img.naturalWidth) {
        ctx.drawImage(img, left + x * size, top + y * size, size, size);
      }
    }
  }
}
function fit() {
  canvas.width = innerWidth; canvas.height = innerHeight;
  if (!scale) scale = Math.min(canvas.width, canvas.height);
  draw();
}
let drag = null;
canvas.addEventListener("mousedown", (e) => { drag = [e.clientX, e.clientY]; });
addEventListener("mouseup", () => { drag = null; });
addEventListener("mousemove", (e) => {
  if (!drag) return;
  cx -= (e.clientX - drag[0]) / scale; cy -= (e.clientY - drag[1]) / scale;
  drag = [e.clientX, e.clientY]; draw();
});
canvas.addEventListener("wheel", (e) => {
  e.preventDefault();
  const factor = Math.exp(-e.deltaY / 500);
  const dx = e.clientX - canvas.width / 2, dy = e.clientY - canvas.height / 2;
  const px = dx / scale + cx, py = dy / scale + cy;
  scale = Math.min(Math.max(scale * factor, 64), TILE * 2 ** (MAX_ZOOM + 4));
  cx = px - dx / scale; cy = py - dy / scale;
  draw();
}, { passive: false });
addEventListener("resize", fit);
fit();
</script></body></html>
"""


def write_viewer(out: str | Path, zoom: int) -> Path:
    """A one-page viewer beside the tile tree (no library, nothing loaded from the network)."""
    path = Path(out) / "index.html"
    path.write_text(_VIEWER.replace("@MAX_ZOOM@", str(zoom)))
    return path
