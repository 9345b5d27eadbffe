"""Where an image lies on the map: windows, frames, cell edges and the cells under a window.

Stored maps are (theta2, theta1) with ascending, equally spaced cell centres; a window is a
rectangle in rad; a frame is a window at a pixel size.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import xarray as xr

from pipeline.errors import UserError

__all__ = [
    "Frame",
    "Window",
    "WindowError",
    "cell_edges",
    "cells_in",
    "cells_window",
    "fit_size",
    "overlapping_cells",
    "window_cells",
    "zoom_windows",
]


class WindowError(UserError, ValueError):
    """A window that is empty, reversed, or holds no cell of the map."""


@dataclass(frozen=True)
class Window:
    """A rectangle of the map: (low, high) along θ1 and along θ2, in rad."""

    theta1: tuple[float, float]
    theta2: tuple[float, float]

    def __post_init__(self) -> None:
        for name in ("theta1", "theta2"):
            low, high = getattr(self, name)
            if not low < high:
                raise WindowError(f"{name}: the window [{low}, {high}] is empty or reversed")


@dataclass(frozen=True)
class Frame:
    """One image to make: a window of the map at width x height pixels."""

    window: Window
    width: int
    height: int

    def pixel_centres(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """(θ1 of each column, θ2 of each row, ascending) of the pixel centres, rad."""
        (a, b), (c, d) = self.window.theta1, self.window.theta2
        theta1 = a + (np.arange(self.width) + 0.5) * (b - a) / self.width
        theta2 = c + (np.arange(self.height) + 0.5) * (d - c) / self.height
        return theta1, theta2


def cell_edges(centres: npt.NDArray[np.floating]) -> tuple[float, float]:
    """Outer edges (rad) of a run of equally spaced cell centres."""
    if len(centres) == 1:
        return float(centres[0]) - math.pi, float(centres[0]) + math.pi
    step = (float(centres[-1]) - float(centres[0])) / (len(centres) - 1)
    return float(centres[0]) - step / 2, float(centres[-1]) + step / 2


def window_cells(dataset: xr.Dataset, window: Window) -> xr.Dataset:
    """The cells of a dataset whose centres lie inside a window."""
    t1, t2 = dataset["theta1"].values, dataset["theta2"].values
    cols = np.flatnonzero((t1 >= window.theta1[0]) & (t1 <= window.theta1[1]))
    rows = np.flatnonzero((t2 >= window.theta2[0]) & (t2 <= window.theta2[1]))
    if len(cols) == 0 or len(rows) == 0:
        raise WindowError(f"the window {window} holds no cell centres of the map")
    return dataset.isel(theta1=slice(cols[0], cols[-1] + 1), theta2=slice(rows[0], rows[-1] + 1))


def cells_window(dataset: xr.Dataset) -> Window:
    """The window covered by a dataset's cells (outer edges)."""
    return Window(cell_edges(dataset["theta1"].values), cell_edges(dataset["theta2"].values))


def fit_size(cells: tuple[int, int], size: int | None) -> tuple[int, int]:
    """(width, height) in px with the longer side `size` (None: one pixel per cell).

    `cells` is (rows, columns); the aspect ratio of the cells is kept.
    """
    rows, cols = cells
    if size is None:
        return cols, rows
    scale = size / max(rows, cols)
    return max(1, round(cols * scale)), max(1, round(rows * scale))


def cells_in(centres: npt.NDArray[np.floating], low: float, high: float) -> int:
    """How many ascending centres lie in [low, high], by bisection, without touching the data."""
    return int(np.searchsorted(centres, high, "right") - np.searchsorted(centres, low, "left"))


def overlapping_cells(array: xr.DataArray, window: Window) -> xr.DataArray:
    """The cells that overlap the window at all: centres within half a cell of it."""
    picks = {}
    for dim, (low, high) in (("theta1", window.theta1), ("theta2", window.theta2)):
        centres = array[dim].values
        half = (cell_edges(centres)[1] - cell_edges(centres)[0]) / len(centres) / 2
        inside = np.flatnonzero((centres > low - half) & (centres < high + half))
        if len(inside) == 0:
            raise WindowError(f"the window {window} does not overlap the map")
        picks[dim] = slice(inside[0], inside[-1] + 1)
    return array.isel(picks)


def zoom_windows(
    extent: Window, centre: tuple[float, float], depth: float, frames: int
) -> list[Window]:
    """Windows of a continuous zoom: the whole extent, shrinking by `depth` in all, geometrically.

    Frame k spans extent / depth**(k / (frames - 1)) around `centre` (rad), shifted where needed
    to stay inside the extent; the aspect ratio is the extent's.
    """
    (a, b), (c, d) = extent.theta1, extent.theta2
    windows = []
    for k in range(frames):
        scale = depth ** (-k / (frames - 1)) if frames > 1 else 1.0
        half1, half2 = (b - a) * scale / 2, (d - c) * scale / 2
        mid1 = min(max(centre[0], a + half1), b - half1)
        mid2 = min(max(centre[1], c + half2), d - half2)
        windows.append(Window((mid1 - half1, mid1 + half1), (mid2 - half2, mid2 + half2)))
    return windows
