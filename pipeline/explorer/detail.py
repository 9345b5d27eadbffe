"""What live detail a view needs, and painting what has arrived over the provisional picture.

A view needs detail when the map's cells are larger than its pixels or the view reaches past
the stored grid. It then wants two passes of quadtree tiles: a quarter-resolution pass (cells
two quadtree levels coarser, up to four pixels on a side: a sixteenth of the work) when that is
still finer than the store (else the level between, if that is), then the full pass (cells no
larger than a pixel). Each pixel shows the cell holding its centre, from the finest pass that
has that tile, so a sampled pixel is the colour of `kernels.flip_times` at that cell's centre.
Tiles are painted as they arrive onto the page's `Canvas`, each pixel once per level, so a
landing tile costs its own pixels, not a repaint of the view.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from pipeline.explorer.live import LiveTiles
from pipeline.explorer.quadtree import QUAD_CELLS, QuadTile, level_for, plan_view
from pipeline.pictures import ColourScale, Window, shade_times

__all__ = [
    "COARSE_LEVELS",
    "Canvas",
    "Detail",
    "LiveCell",
    "find_live_cell",
    "paint_detail",
    "plan_detail",
]

COARSE_LEVELS = 2  # the first pass's cells: 2^2 = 4 times a full cell's side


@dataclass(frozen=True)
class Detail:
    """The passes of tiles a view wants, coarse first, each nearest the centre first."""

    passes: tuple[tuple[QuadTile, ...], ...]

    @property
    def tiles(self) -> list[QuadTile]:
        return [tile for tiles in self.passes for tile in tiles]

    @property
    def levels(self) -> list[int]:
        return [tiles[0].level for tiles in self.passes if tiles]


@dataclass(frozen=True)
class LiveCell:
    """A computed live cell: its centre (rad) and flip time (s, inf: none by t_max)."""

    theta1: float
    theta2: float
    flip_time: float
    level: int
    row: int  # global indices of the cell in its level
    col: int


def plan_detail(
    window: Window, width: int, height: int, stored: Window, cells: tuple[int, int]
) -> Detail:
    """The detail a view of `width` x `height` px needs over a map of `cells` (rows, cols)."""
    pixel = min(
        (window.theta1[1] - window.theta1[0]) / width,
        (window.theta2[1] - window.theta2[0]) / height,
    )
    stored_step = min(
        (stored.theta1[1] - stored.theta1[0]) / cells[1],
        (stored.theta2[1] - stored.theta2[0]) / cells[0],
    )
    inside = (
        stored.theta1[0] <= window.theta1[0]
        and window.theta1[1] <= stored.theta1[1]
        and stored.theta2[0] <= window.theta2[0]
        and window.theta2[1] <= stored.theta2[1]
    )
    if inside and stored_step <= pixel:
        return Detail(())
    full = level_for(pixel)
    passes = []
    for coarse in range(max(0, full - COARSE_LEVELS), full):
        if 2 * math.pi / (QUAD_CELLS << coarse) < stored_step:  # finer than the store
            passes.append(tuple(plan_view(window.theta1, window.theta2, coarse)))
            break
    passes.append(tuple(plan_view(window.theta1, window.theta2, full)))
    return Detail(tuple(passes))


def _pixel_centres(low: float, high: float, n: int) -> npt.NDArray[np.float64]:
    return low + (np.arange(n) + 0.5) * ((high - low) / n)


class Canvas:
    """A view's picture as tiles land: RGBA rows bottom (low θ2) to top, the quadtree level
    each pixel was painted from (-1: the provisional base), and the tiles painted so far."""

    def __init__(self, base: npt.NDArray[np.uint8]) -> None:
        self.rgba = base.copy()
        self.level = np.full(base.shape[:2], -1, np.int16)
        self.painted: set[QuadTile] = set()


def paint_detail(
    canvas: Canvas,
    window: Window,
    detail: Detail,
    live: LiveTiles,
    scale: ColourScale,
) -> tuple[int, int]:
    """Paint the tiles that arrived since the last call; (arrived in all, wanted).

    A pixel takes a tile's cell only if no finer tile painted it already, so the passes may
    land in any order.
    """
    height, width = canvas.level.shape
    xs = _pixel_centres(*window.theta1, width)
    ys = _pixel_centres(*window.theta2, height)
    for tile in detail.tiles:
        if tile in canvas.painted:
            continue
        values = live.get(tile)
        if values is None:
            continue
        canvas.painted.add(tile)
        a, b, c, d = tile.bounds()
        j0, j1 = np.searchsorted(xs, [a, b])
        i0, i1 = np.searchsorted(ys, [c, d])
        if j0 == j1 or i0 == i1:
            continue
        cols = np.clip(np.floor((xs[j0:j1] - a) / tile.step).astype(np.intp), 0, QUAD_CELLS - 1)
        rows = np.clip(np.floor((ys[i0:i1] - c) / tile.step).astype(np.intp), 0, QUAD_CELLS - 1)
        coarser = canvas.level[i0:i1, j0:j1] < tile.level
        block = canvas.rgba[i0:i1, j0:j1]
        block[coarser] = shade_times(values[np.ix_(rows, cols)], scale)[coarser]
        canvas.level[i0:i1, j0:j1][coarser] = tile.level
    return len(canvas.painted), len(detail.tiles)


def find_live_cell(
    theta1: float, theta2: float, detail: Detail, live: LiveTiles
) -> LiveCell | None:
    """The finest computed cell of the view's detail that holds (θ1, θ2) (rad), if any."""
    for tiles in reversed(detail.passes):
        for tile in tiles:
            a, b, c, d = tile.bounds()
            if not (a <= theta1 < b and c <= theta2 < d):
                continue
            values = live.get(tile)
            if values is None:
                break
            col = min(QUAD_CELLS - 1, int((theta1 - a) // tile.step))
            row = min(QUAD_CELLS - 1, int((theta2 - c) // tile.step))
            axis1, axis2 = tile.axes()
            return LiveCell(
                float(axis1[col]),
                float(axis2[row]),
                float(values[row, col]),
                tile.level,
                tile.row * QUAD_CELLS + row,
                tile.col * QUAD_CELLS + col,
            )
    return None
