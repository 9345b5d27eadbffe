"""The fixed quadtree of the (θ1, θ2) plane that live detail is computed on, planned as data.

Level L splits the square [-π, π]² into 2^L x 2^L tiles of QUAD_CELLS x QUAD_CELLS cells, so a
tile's cells are the same numbers whichever view asked for them (and a cache of them is reusable
by any later view). Cell centres come from global integer indices through `tiling.centres`, as a
map's do, so they stay exact in float64 down to windows of 1e-9 rad (level 35).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from pipeline.tiling import centres

__all__ = ["MAX_LEVEL", "PLANE", "QUAD_CELLS", "QuadTile", "level_for", "plan_view"]

PLANE = (-math.pi, math.pi)  # rad, both axes
QUAD_CELLS = 128  # cells along a tile's side: 64 KB of float32, a fraction of a second to compute
# 2π / (128 · 2^36) = 7e-13 rad cells: a 1e-9 rad window at 600 px still has a cell per pixel.
MAX_LEVEL = 36


@dataclass(frozen=True, order=True)
class QuadTile:
    """Tile (row along θ2, col along θ1) of quadtree level `level`."""

    level: int
    row: int
    col: int

    @property
    def cells(self) -> int:
        """Cells along each axis of the whole plane at this level."""
        return QUAD_CELLS << self.level

    @property
    def step(self) -> float:
        """A cell's side (rad)."""
        return (PLANE[1] - PLANE[0]) / self.cells

    @property
    def key(self) -> str:
        """A name for the tile's task and its cache chunk."""
        return f"L{self.level}-{self.row}-{self.col}"

    def axes(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """The tile's cell centres along θ1 (its columns) and θ2 (its rows), rad."""
        n, c, r = self.cells, self.col * QUAD_CELLS, self.row * QUAD_CELLS
        return centres(PLANE, n, c, c + QUAD_CELLS), centres(PLANE, n, r, r + QUAD_CELLS)

    def centres(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Flat (θ1, θ2) of the tile's cell centres, rows along θ2, row-major (rad)."""
        theta1, theta2 = np.meshgrid(*self.axes())
        return theta1.ravel(), theta2.ravel()

    def bounds(self) -> tuple[float, float, float, float]:
        """(θ1 low, θ1 high, θ2 low, θ2 high) of the tile's outer cell edges (rad)."""
        side = self.step * QUAD_CELLS
        return (
            PLANE[0] + self.col * side,
            PLANE[0] + (self.col + 1) * side,
            PLANE[0] + self.row * side,
            PLANE[0] + (self.row + 1) * side,
        )


def level_for(pixel: float) -> int:
    """The coarsest level whose cells are no larger than a pixel of `pixel` rad."""
    if not pixel > 0:
        raise ValueError(f"pixel: expected a positive size in rad, got {pixel}")
    need = (PLANE[1] - PLANE[0]) / (QUAD_CELLS * pixel)
    return min(MAX_LEVEL, max(0, math.ceil(math.log2(need))))


def _span(low: float, high: float, level: int) -> range:
    side = (PLANE[1] - PLANE[0]) / (1 << level)
    n = 1 << level
    first = max(0, math.floor((low - PLANE[0]) / side))
    last = min(n - 1, math.floor((high - PLANE[0]) / side))
    return (
        range(first, last + 1) if first <= last and high > PLANE[0] and low < PLANE[1] else range(0)
    )


def plan_view(
    theta1: tuple[float, float], theta2: tuple[float, float], level: int
) -> list[QuadTile]:
    """The level's tiles that overlap a window (rad), the one nearest its centre first."""
    middle = ((theta1[0] + theta1[1]) / 2, (theta2[0] + theta2[1]) / 2)
    tiles = [
        QuadTile(level, row, col) for row in _span(*theta2, level) for col in _span(*theta1, level)
    ]

    def distance(tile: QuadTile) -> float:
        a, b, c, d = tile.bounds()
        return math.hypot((a + b) / 2 - middle[0], (c + d) / 2 - middle[1])

    return sorted(tiles, key=distance)
