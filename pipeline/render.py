"""Render the flip-time map of a zarr store to images through datashader.

A render is described first (`Frame`: which window at what pixel size), then made from the
coarsest pyramid level that still has a cell per pixel: datashader's `Canvas.raster` averages
three bands per pixel (colour coordinate of the flipping cells, fraction that never flip,
fraction not computed) and `colours.shade_classes` turns them into RGBA. At a cell per pixel the
raster is the identity, so a zoom render equals the store's cells shaded one by one.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import dask.array as da
import datashader as ds
import numpy as np
import numpy.typing as npt
import xarray as xr
from PIL import Image

from pipeline import store as pipeline_store
from pipeline.colours import (
    NO_FLIP,
    PENDING,
    ColourScale,
    Scheme,
    classify_fractions,
    shade_classes,
)
from pipeline.island import island_margin, time_unit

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


class StoreError(pipeline_store.StoreError):
    """A path that is not a readable flip-time store."""


@dataclass(frozen=True)
class Window:
    """A rectangle of the map: (low, high) along θ1 and along θ2, in rad."""

    theta1: tuple[float, float]
    theta2: tuple[float, float]

    def __post_init__(self) -> None:
        for name in ("theta1", "theta2"):
            low, high = getattr(self, name)
            if not low < high:
                raise ValueError(f"{name}: the window [{low}, {high}] is empty or reversed")


@dataclass(frozen=True)
class MapInfo:
    """What a store says about how its map was made."""

    physics: Mapping[str, Any]
    pendulum: str
    t_max: float
    zooms: Mapping[str, Window]
    shape: tuple[int, int]  # (rows along θ2, columns along θ1)
    extent: Window  # outer cell edges

    @property
    def time_unit(self) -> float:
        """sqrt(l/g) in s."""
        return time_unit(self.physics)

    def colour_scale(
        self, scheme: Scheme = "log", cmap: str = "bmy", span: tuple[float, float] | None = None
    ) -> ColourScale:
        """The store's colour scale: by default from one sqrt(l/g) to t_max."""
        if span is None:
            span = (min(self.time_unit, self.t_max / 10), self.t_max)
        return ColourScale(scheme=scheme, span=span, time_unit=self.time_unit, cmap=cmap)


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


def open_map(path: str | Path) -> xr.Dataset:
    """Open a store's root (level 0) lazily; StoreError if it is not a flip-time store."""
    path = Path(path)
    if not path.exists():
        raise StoreError(f"{path}: no such store")
    try:
        dataset = xr.open_zarr(path, consolidated=None)
    except Exception as exc:  # zarr and xarray raise many kinds for a folder that is no store
        raise StoreError(f"{path}: not a zarr store ({exc})") from None
    if "flip_time" not in dataset or dataset["flip_time"].dims != ("theta2", "theta1"):
        raise StoreError(f"{path}: no flip_time array with dimensions (theta2, theta1)")
    return dataset


def _job_attrs(attrs: Mapping[str, Any]) -> Mapping[str, Any]:
    # The job's sections may sit at the root of the attributes or under one key.
    for key in ("config", "job"):
        if isinstance(attrs.get(key), Mapping) and "physics" in attrs[key]:
            return attrs[key]
    return attrs


def cell_edges(centres: npt.NDArray[np.floating]) -> tuple[float, float]:
    """Outer edges (rad) of a run of equally spaced cell centres."""
    if len(centres) == 1:
        return float(centres[0]) - math.pi, float(centres[0]) + math.pi
    step = (float(centres[-1]) - float(centres[0])) / (len(centres) - 1)
    return float(centres[0]) - step / 2, float(centres[-1]) + step / 2


def read_map_info(dataset: xr.Dataset) -> MapInfo:
    """The physics, flip settings, zoom windows, shape and extent recorded in a store."""
    from pipeline.config import parse_angle

    job = _job_attrs(dataset.attrs)
    try:
        physics = dict(job["physics"])
        flip = job.get("flip", {})
        zooms = {
            name: Window(
                tuple(parse_angle(v) for v in z["theta1"]),
                tuple(parse_angle(v) for v in z["theta2"]),
            )
            for name, z in (job.get("zooms") or {}).items()
        }
    except (KeyError, TypeError, ValueError) as exc:
        raise StoreError(f"the store's attributes do not describe its job ({exc})") from None
    extent = Window(cell_edges(dataset["theta1"].values), cell_edges(dataset["theta2"].values))
    return MapInfo(
        physics=physics,
        pendulum=str(flip.get("pendulum", "second")),
        t_max=float(flip.get("t_max", 25.0)),
        zooms=zooms,
        shape=tuple(dataset["flip_time"].shape),
        extent=extent,
    )


def window_cells(dataset: xr.Dataset, window: Window) -> xr.Dataset:
    """The cells of a dataset whose centres lie inside a window."""
    t1, t2 = dataset["theta1"].values, dataset["theta2"].values
    cols = np.flatnonzero((t1 >= window.theta1[0]) & (t1 <= window.theta1[1]))
    rows = np.flatnonzero((t2 >= window.theta2[0]) & (t2 <= window.theta2[1]))
    if len(cols) == 0 or len(rows) == 0:
        raise ValueError(f"the window {window} holds no cell centres of the map")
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


def _cells_in(centres: npt.NDArray[np.floating], low: float, high: float) -> int:
    # Centres ascend: count those in [low, high] by bisection, without touching the data.
    return int(np.searchsorted(centres, high, "right") - np.searchsorted(centres, low, "left"))


def choose_level(levels: list[xr.Dataset], frame: Frame) -> xr.Dataset:
    """The coarsest level with at least one cell per pixel over the frame's window."""
    for level in reversed(levels):
        cols = _cells_in(level["theta1"].values, *frame.window.theta1)
        rows = _cells_in(level["theta2"].values, *frame.window.theta2)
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
        cells = _padded_window(level["flip_time"], cover)
        if cells.size <= MAX_IN_MEMORY_CELLS:
            loaded[index] = cells.to_dataset().load()
    return loaded


def _padded_window(flip_time: xr.DataArray, window: Window) -> xr.DataArray:
    # Cells that overlap the window at all: centres within half a cell of it.
    picks = {}
    for dim, (low, high) in (("theta1", window.theta1), ("theta2", window.theta2)):
        centres = flip_time[dim].values
        half = (cell_edges(centres)[1] - cell_edges(centres)[0]) / len(centres) / 2
        inside = np.flatnonzero((centres > low - half) & (centres < high + half))
        if len(inside) == 0:
            raise ValueError(f"the window {window} does not overlap the map")
        picks[dim] = slice(inside[0], inside[-1] + 1)
    return flip_time.isel(picks)


def _bands(times: npt.NDArray | da.Array, scale: ColourScale) -> npt.NDArray | da.Array:
    if isinstance(times, da.Array):
        u = da.map_blocks(scale.coordinate, times, dtype=np.float32)
        return da.stack([u, da.isinf(times).astype(np.float32), da.isnan(times).astype(np.float32)])
    u = scale.coordinate(times)
    return np.stack([u, np.isinf(times).astype(np.float32), np.isnan(times).astype(np.float32)])


def aggregate_map(
    flip_time: xr.DataArray, frame: Frame, scale: ColourScale
) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.float32]]:
    """Pixel classes and mean colour coordinates of a frame, rows ascending in θ2.

    `flip_time` may be numpy- or dask-backed; only the cells under the window are read.
    """
    source = _padded_window(flip_time, frame.window)
    if source.size <= MAX_IN_MEMORY_CELLS:
        source = source.load()
    bands = xr.DataArray(
        _bands(source.data, scale),
        dims=("band", "theta2", "theta1"),
        coords={"theta1": source["theta1"], "theta2": source["theta2"]},
    )
    canvas = ds.Canvas(
        plot_width=frame.width,
        plot_height=frame.height,
        x_range=frame.window.theta1,
        y_range=frame.window.theta2,
    )
    # Means skip non-finite values, so band 0 averages the flipping cells only.
    out = canvas.raster(bands, agg="mean", interpolate="nearest")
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
    inside = island_margin(theta1[None, :], theta2[:, None], info.physics, info.pendulum) > 0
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
) -> Picture:
    """Render one frame from the best of a store's pyramid levels (level 0 first)."""
    level = choose_level(levels, frame)
    log.debug(
        "frame %dx%d of %s from a level of %s cells",
        frame.width,
        frame.height,
        frame.window,
        level["flip_time"].shape,
    )
    classes, u = aggregate_map(level["flip_time"], frame, scale)
    rgba = shade_classes(classes, u, scale)
    if island:
        rgba = overlay_island(rgba, frame, info)
    return Picture(
        rgba=rgba[::-1],
        frame=frame,
        pending_pixels=float(np.mean(classes == PENDING)),
        no_flip_pixels=float(np.mean(classes == NO_FLIP)),
    )


def write_png(rgba: npt.NDArray[np.uint8], path: str | Path) -> Path:
    """Write an RGBA image (opaque) as an RGB PNG; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # compress_level 1: a 3162² map writes in a fraction of the time of the default 6, for a
    # file about 30 % larger.
    Image.fromarray(np.ascontiguousarray(rgba[..., :3])).save(path, compress_level=1)
    return path
