"""Rasterise a stored map through datashader: one frame from the best pyramid level.

A render is described first (`Frame`: which window at what pixel size), then made from the
coarsest pyramid level that still has a cell per pixel: datashader's `Canvas.raster` averages
three bands per pixel (colour coordinate of the flipping cells, fraction that never flip,
fraction not computed) and `colours.shade_classes` turns them into RGBA. At a cell per pixel the
raster is the identity, so a zoom render equals the store's cells shaded one by one.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

# Before datashader, whose import makes numba's CPU target: the kernels' CPU features
# (kernels/jit.py) must be in it, or a kernel compiled or loaded in this process would not be
# the one its workers cache and load (tests/test_warmup.py).
import kernels.jit  # noqa: F401

# isort: split
import dask.array as da
import datashader as ds
import numpy as np
import numpy.typing as npt
import xarray as xr

import kernels
from pipeline.metrics import CERTAINTY_PENDING
from pipeline.pictures.colours import (
    NO_FLIP,
    PENDING,
    ColourScale,
    classify_fractions,
    grey_flagged,
    shade_classes,
)
from pipeline.pictures.geometry import Frame, Window, cells_in, overlapping_cells
from pipeline.pictures.maps import MapInfo

__all__ = [
    "MAX_IN_MEMORY_CELLS",
    "Picture",
    "aggregate_map",
    "frame_canvas",
    "choose_level",
    "flagged_fraction",
    "overlay_island",
    "preload",
    "render_frame",
]

log = logging.getLogger(__name__)

ISLAND_RGBA = (0, 230, 255, 255)  # cyan: in none of the palettes, visible on black
# Above this many cells a window stays dask-backed (datashader resamples it chunk by chunk,
# slower but bounded in memory); below it is loaded once, which is 20x faster to resample.
MAX_IN_MEMORY_CELLS = 2**27


def _cache_datashader_kernels() -> None:
    # datashader jit-compiles its resampling kernels afresh in every process: about 5 s of
    # CPU, a sixth of `dpfractal render`'s 30 s budget (issue 5). numba's on-disk cache
    # (Dispatcher.enable_caching, invalidated when datashader's source changes) keeps them.
    from datashader import resampling
    from numba.core.dispatcher import Dispatcher

    for name in ("_downsample_2d_mean", "_upsample_2d_nearest", "_get_dimensions"):
        kernel = getattr(resampling, name, None)
        if isinstance(kernel, Dispatcher):
            try:
                kernel.enable_caching()
            except RuntimeError as exc:  # no writable cache folder: compile each time
                log.debug("cannot cache datashader's %s: %s", name, exc)


_cache_datashader_kernels()


def choose_level(levels: list[xr.Dataset], frame: Frame) -> xr.Dataset:
    """The coarsest level with at least one cell per pixel over the frame's window."""
    for level in reversed(levels):
        cols = cells_in(level["theta1"].values, *frame.window.theta1)
        rows = cells_in(level["theta2"].values, *frame.window.theta2)
        if cols >= frame.width and rows >= frame.height:
            return level
    return levels[0]


def preload(levels: list[xr.Dataset], frames: list[Frame]) -> list[xr.Dataset]:
    """The levels, with those that frames will read loaded into memory once (window only).

    A render of several sizes then reads each needed level from the store once; levels too
    big for memory stay lazy.
    """
    loaded = list(levels)
    for index, level in enumerate(levels):
        windows = [f.window for f in frames if choose_level(levels, f) is level]
        if not windows:
            continue
        cover = Window(
            (min(w.theta1[0] for w in windows), max(w.theta1[1] for w in windows)),
            (min(w.theta2[0] for w in windows), max(w.theta2[1] for w in windows)),
        )
        cells = overlapping_cells(level["flip_time"], cover)
        if cells.size <= MAX_IN_MEMORY_CELLS:
            loaded[index] = cells.to_dataset().load()
    return loaded


def _bands(times: npt.NDArray | da.Array, scale: ColourScale) -> npt.NDArray | da.Array:
    if isinstance(times, da.Array):
        u = da.map_blocks(scale.coordinate, times, dtype=np.float32)
        return da.stack([u, da.isinf(times).astype(np.float32), da.isnan(times).astype(np.float32)])
    u = scale.coordinate(times)
    return np.stack([u, np.isinf(times).astype(np.float32), np.isnan(times).astype(np.float32)])


def frame_canvas(frame: Frame) -> ds.Canvas:
    """The datashader canvas of a frame: its pixels over its window (rad)."""
    return ds.Canvas(
        plot_width=frame.width,
        plot_height=frame.height,
        x_range=frame.window.theta1,
        y_range=frame.window.theta2,
    )


def flagged_fraction(certainty: xr.DataArray, frame: Frame) -> npt.NDArray[np.float64]:
    """Per pixel, the fraction of its computed cells with any certainty flag (rows ascending)."""
    source = overlapping_cells(certainty, frame.window).load()
    flags = np.asarray(source.values)
    band = np.where(flags == CERTAINTY_PENDING, np.nan, (flags != 0).astype(np.float32))
    cells = xr.DataArray(
        band[None],
        dims=("band", "theta2", "theta1"),
        coords={"theta1": source["theta1"], "theta2": source["theta2"]},
    )
    out = frame_canvas(frame).raster(cells, agg="mean", interpolate="nearest")
    values = np.asarray(out.values)[0]
    return values[::-1] if out["theta2"].values[0] > out["theta2"].values[-1] else values


def aggregate_map(
    flip_time: xr.DataArray,
    frame: Frame,
    scale: ColourScale,
    in_memory_cells: int = MAX_IN_MEMORY_CELLS,
) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.float32]]:
    """Pixel classes and mean colour coordinates of a frame, rows ascending in θ2.

    `flip_time` may be numpy- or dask-backed; only the cells under the window are read, loaded
    at once when they are at most `in_memory_cells`, else resampled chunk by chunk.
    """
    source = overlapping_cells(flip_time, frame.window)
    if source.size <= in_memory_cells:
        source = source.load()
    bands = xr.DataArray(
        _bands(source.data, scale),
        dims=("band", "theta2", "theta1"),
        coords={"theta1": source["theta1"], "theta2": source["theta2"]},
    )
    # Means skip non-finite values, so band 0 averages the flipping cells only.
    out = frame_canvas(frame).raster(bands, agg="mean", interpolate="nearest")
    values = np.asarray(out.values)
    if out["theta2"].values[0] > out["theta2"].values[-1]:
        values = values[:, ::-1]
    u, no_flip, pending = values
    return classify_fractions(pending, no_flip), u


def overlay_island(
    rgba: npt.NDArray[np.uint8], frame: Frame, info: MapInfo
) -> npt.NDArray[np.uint8]:
    """Draw the energy island's boundary (pixels just inside it) on an image, rows ascending."""
    theta1, theta2 = frame.pixel_centres()
    margin = kernels.island_margin(
        theta1[None, :], theta2[:, None], info.physics, pendulum=info.pendulum
    )
    inside = margin > 0
    edge = np.zeros_like(inside)
    edge[1:] |= inside[1:] & ~inside[:-1]
    edge[:-1] |= inside[:-1] & ~inside[1:]
    edge[:, 1:] |= inside[:, 1:] & ~inside[:, :-1]
    edge[:, :-1] |= inside[:, :-1] & ~inside[:, 1:]
    out = rgba.copy()
    out[edge] = ISLAND_RGBA
    return out


@dataclass(frozen=True)
class Picture:
    """A finished render: RGBA rows top (high θ2) to bottom, and what it shows."""

    rgba: npt.NDArray[np.uint8]
    frame: Frame
    pending_pixels: float  # fraction of pixels shown as not computed
    no_flip_pixels: float


def render_frame(
    levels: list[xr.Dataset],
    frame: Frame,
    info: MapInfo,
    scale: ColourScale,
    island: bool = False,
    in_memory_cells: int = MAX_IN_MEMORY_CELLS,
    certainty: xr.DataArray | None = None,
) -> Picture:
    """Render one frame from the best of a store's pyramid levels (level 0 first).

    With `certainty` (the store's certainty array), flagged cells are greyed.
    """
    level = choose_level(levels, frame)
    log.debug(
        "frame %dx%d of %s from a level of %s cells",
        frame.width,
        frame.height,
        frame.window,
        level["flip_time"].shape,
    )
    classes, u = aggregate_map(level["flip_time"], frame, scale, in_memory_cells)
    rgba = shade_classes(classes, u, scale)
    if certainty is not None:
        rgba = grey_flagged(rgba, flagged_fraction(certainty, frame))
    if island:
        rgba = overlay_island(rgba, frame, info)
    return Picture(
        rgba=rgba[::-1],
        frame=frame,
        pending_pixels=float(np.mean(classes == PENDING)),
        no_flip_pixels=float(np.mean(classes == NO_FLIP)),
    )
