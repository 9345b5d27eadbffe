"""Tiles of the map, their cell centres and the order they are computed in (pure planning).

Arrays are (rows along theta2, columns along theta1), like the store. Coordinates always come
from global integer indices, so a tile's centres equal the untiled map's centres bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from pipeline.config import Grid

__all__ = [
    "Tile",
    "TileTask",
    "axis_centres",
    "centres",
    "estimate_cost",
    "is_symmetric",
    "lost_symmetry",
    "mirror_of",
    "nearest_divisors",
    "pending_tiles",
    "plan_tasks",
    "plan_tiles",
    "tile_centres",
]

# Cost estimates look at a strided sample of this many cells per axis of a tile.
_COST_SAMPLES = 16


def centres(
    window: tuple[float, float], n: int, start: int = 0, stop: int | None = None
) -> npt.NDArray[np.float64]:
    """Cell centres (rad) with global indices start..stop-1 of n cells across window.

    Written as mid + (i + 0.5 - n/2)·step rather than lo + (i + 0.5)·step: the same number
    mathematically, but on a window symmetric about 0 cell i and cell n-1-i come out as exact
    negatives, which the mirror pairing relies on (tests/test_tiling.py::test_mirror_centres_exact).
    """
    low, high = window
    middle = (low + high) / 2
    step = (high - low) / n
    index = np.arange(start, n if stop is None else stop, dtype=np.float64)
    return middle + (index + 0.5 - n / 2) * step


def axis_centres(grid: Grid) -> dict[str, npt.NDArray[np.float64]]:
    """The cell centres (rad) along each axis of the grid: the store's coordinates."""
    n_rows, n_cols = grid.shape
    return {"theta1": centres(grid.theta1, n_cols), "theta2": centres(grid.theta2, n_rows)}


def tile_centres(grid: Grid, tile: Tile) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Flat (theta1, theta2) of a tile's cell centres (rad), rows along theta2, row-major."""
    n_rows, n_cols = grid.shape
    theta1, theta2 = np.meshgrid(
        centres(grid.theta1, n_cols, tile.col_start, tile.col_stop),
        centres(grid.theta2, n_rows, tile.row_start, tile.row_stop),
    )
    return theta1.ravel(), theta2.ravel()


@dataclass(frozen=True, order=True)
class Tile:
    """One tile (and one zarr chunk): tile indices and global index bounds, stop exclusive."""

    row: int
    col: int
    row_start: int
    row_stop: int
    col_start: int
    col_stop: int

    @property
    def rows(self) -> slice:
        return slice(self.row_start, self.row_stop)

    @property
    def cols(self) -> slice:
        return slice(self.col_start, self.col_stop)

    @property
    def shape(self) -> tuple[int, int]:
        return (self.row_stop - self.row_start, self.col_stop - self.col_start)

    @property
    def size(self) -> int:
        return (self.row_stop - self.row_start) * (self.col_stop - self.col_start)


@dataclass(frozen=True)
class TileTask:
    """Compute `tile`; when `mirror` is set, also write it (tile's values flipped on both axes)."""

    tile: Tile
    mirror: Tile | None
    cost: float

    @property
    def points(self) -> int:
        """Cells written by this task."""
        return self.tile.size + (self.mirror.size if self.mirror is not None else 0)


def plan_tiles(grid: Grid) -> list[Tile]:
    """All tiles of the grid, row-major; edge tiles are cut short where n is not a multiple."""
    (n_rows, n_cols), (t_rows, t_cols) = grid.shape, grid.tile_shape
    return [
        Tile(
            row=r0 // t_rows,
            col=c0 // t_cols,
            row_start=r0,
            row_stop=min(r0 + t_rows, n_rows),
            col_start=c0,
            col_stop=min(c0 + t_cols, n_cols),
        )
        for r0 in range(0, n_rows, t_rows)
        for c0 in range(0, n_cols, t_cols)
    ]


def is_symmetric(grid: Grid) -> bool:
    """Whether tile (p, q) is the exact point mirror of tile (P-1-p, Q-1-q)."""
    (n_rows, n_cols), (t_rows, t_cols) = grid.shape, grid.tile_shape
    windows_centred = all(low == -high for low, high in (grid.theta1, grid.theta2))
    return windows_centred and n_rows % t_rows == 0 and n_cols % t_cols == 0


def lost_symmetry(grid: Grid) -> str | None:
    """Why a window symmetric about 0 still computes every tile, or None when it does not.

    Mirror pairing needs each tile size to divide its axis; the message names the nearest tile
    sizes that do.
    """
    if not all(low == -high for low, high in (grid.theta1, grid.theta2)) or is_symmetric(grid):
        return None
    (n_rows, n_cols), (t_rows, t_cols) = grid.shape, grid.tile_shape
    parts = []
    for axis, n, t in (("theta1", n_cols, t_cols), ("theta2", n_rows, t_rows)):
        if n % t:
            sizes = " or ".join(str(size) for size in nearest_divisors(n, t))
            parts.append(f"tile {t} does not divide the {n} cells along {axis} (try {sizes})")
    return (
        "the window is symmetric about 0 but "
        + "; ".join(parts)
        + ", so mirrored tiles are not paired and every tile is computed (about 2x the work)"
    )


def nearest_divisors(n: int, size: int) -> list[int]:
    """The divisors of n nearest to `size` from below and from above (one when size is one)."""
    divisors = [d for d in range(1, n + 1) if n % d == 0]
    below = [d for d in divisors if d < size]
    above = [d for d in divisors if d > size]
    return ([below[-1]] if below else []) + ([above[0]] if above else [])


def mirror_of(tile: Tile, grid: Grid) -> Tile:
    """The tile holding the cells (-theta1, -theta2) of `tile`'s cells (needs is_symmetric)."""
    (n_rows, n_cols), (t_rows, t_cols) = grid.shape, grid.tile_shape
    return Tile(
        row=n_rows // t_rows - 1 - tile.row,
        col=n_cols // t_cols - 1 - tile.col,
        row_start=n_rows - tile.row_stop,
        row_stop=n_rows - tile.row_start,
        col_start=n_cols - tile.col_stop,
        col_stop=n_cols - tile.col_start,
    )


def pending_tiles(plan: Iterable[Tile], done: Iterable[Tile]) -> list[Tile]:
    """The tiles of `plan` not in `done`, in plan order."""
    finished = set(done)
    return [tile for tile in plan if tile not in finished]


def estimate_cost(
    grid: Grid,
    tile: Tile,
    skip: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
) -> float:
    """Relative cost of a tile: its cells that may flip, from a strided sample.

    Cells where `skip` is True (the energy island) need no integration; without `skip` every
    cell counts.
    """
    if skip is None:
        return float(tile.size)
    rows = np.unique(np.linspace(tile.row_start, tile.row_stop - 1, _COST_SAMPLES).round())
    cols = np.unique(np.linspace(tile.col_start, tile.col_stop - 1, _COST_SAMPLES).round())
    theta2 = centres(grid.theta2, grid.shape[0])[rows.astype(int)]
    theta1 = centres(grid.theta1, grid.shape[1])[cols.astype(int)]
    theta1_2d, theta2_2d = np.meshgrid(theta1, theta2)
    skipped = np.asarray(skip(theta1_2d.ravel(), theta2_2d.ravel()))
    return float(tile.size * (1.0 - skipped.mean()))


def plan_tasks(
    grid: Grid,
    tiles: Iterable[Tile],
    skip: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
) -> list[TileTask]:
    """Tasks for `tiles`, most expensive first; mirrored pairs both in `tiles` become one task.

    A tile whose mirror is not in `tiles` (already done) is computed on its own: the kernel is
    mirror-symmetric bit for bit, so either way the bytes are the same.
    """
    tiles = list(tiles)
    wanted = set(tiles)
    symmetric = is_symmetric(grid)
    tasks = []
    for tile in tiles:
        mirror = mirror_of(tile, grid) if symmetric else None
        if mirror is not None and mirror in wanted and mirror < tile:
            continue  # the pair is planned from its first tile
        pair = mirror if mirror is not None and mirror in wanted and mirror != tile else None
        tasks.append(TileTask(tile=tile, mirror=pair, cost=estimate_cost(grid, tile, skip)))
    # Stable sort: equal costs keep row-major order, so the plan is deterministic.
    return sorted(tasks, key=lambda task: -task.cost)
