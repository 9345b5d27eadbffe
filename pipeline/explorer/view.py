"""What the explorer shows of a store: any window at screen size, and the cell under a pointer.

A `MapView` holds a store's pyramid lazily (xarray over dask: nothing is read until a window is
drawn) and draws a window from the coarsest level that still has a cell per pixel, through the
same `render_frame` and colour scales as `dpfractal render`. A window larger than
IN_MEMORY_CELLS stays dask-backed and datashader resamples it chunk by chunk, so no view of a
large map loads the whole array. Other per-cell arrays of the store are layers, found by their
dimensions, not by name, so arrays that later metrics add show up without a change here.
A sweep's store is viewed one map at a time (`select`), each its own slice of the store.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from datetime import datetime

import colorcet
import dask.array as da
import numpy as np
import numpy.typing as npt
import xarray as xr
import zarr

from pipeline.explorer.sweep import Sweep, open_sweep
from pipeline.pictures import ColourScale, Frame, MapInfo, Window, open_levels, read_map_info
from pipeline.pictures.colours import NO_FLIP_RGBA, PENDING_RGBA, Scheme, shade_times
from pipeline.pictures.geometry import WindowError, overlapping_cells
from pipeline.pictures.raster import frame_canvas, render_frame
from pipeline.store import StoreLocation, done_tiles, last_advanced, open_store
from pipeline.tiling import plan_tiles

__all__ = ["IN_MEMORY_CELLS", "STATUS_NAMES", "Cell", "Layer", "MapView", "find_layers"]

# 4 M cells (16 MB of float32): a window up to this is read at once, bigger ones chunk by chunk
# (with a pyramid no view needs more than 4 cells a pixel; without one, a 10M map stays lazy).
IN_MEMORY_CELLS = 2**22
STATUS_NAMES = {0: "not computed yet", 1: "flipped", 2: "no flip by t_max", 3: "cannot flip"}
# Not layers: status is the flip map's own; horizon (the t_max each cell holds to) changes only
# mid-extension.
_NOT_LAYERS = {"status", "horizon"}
LAYER_CMAP = "fire"


@dataclass(frozen=True)
class Layer:
    """A per-cell array of the store that can be drawn: its name, units and value span."""

    name: str
    units: str
    span: tuple[float, float] | None = None  # finite (min, max) for a layer other than flip_time


def find_layers(root: xr.Dataset, lead: tuple[str, ...] = ()) -> list[Layer]:
    """Every (theta2, theta1) array of a store but status, flip_time first; spans read lazily.

    A sweep's arrays are (*lead, theta2, theta1): each layer's span is then the whole sweep's.
    """
    layers = [Layer("flip_time", "s")]
    dims = (*lead, "theta2", "theta1")
    for name, array in root.data_vars.items():
        if name in _NOT_LAYERS or name == "flip_time" or array.dims != dims:
            continue
        if not np.issubdtype(array.dtype, np.number):
            continue
        values = array.data.astype(np.float64)
        finite = da.where(da.isfinite(values), values, np.nan)
        lo, hi = (float(v) for v in da.compute(da.nanmin(finite), da.nanmax(finite)))
        span = (lo, hi) if math.isfinite(lo) else (0.0, 1.0)
        layers.append(Layer(str(name), str(array.attrs.get("units", "")), span))
    return layers


@dataclass(frozen=True)
class Cell:
    """One stored cell: where it is (rad), its flip time (s), status code and other layers."""

    row: int
    col: int
    theta1: float
    theta2: float
    flip_time: float
    status: int
    layers: dict[str, float] = field(default_factory=dict)

    @property
    def status_name(self) -> str:
        return STATUS_NAMES.get(self.status, f"status {self.status}")

    def describe(self, info: MapInfo) -> str:
        """The hover readout (HTML): where, the flip time in s and in the map's √(l/g), layers."""
        if np.isfinite(self.flip_time):
            flip = f"{self.flip_time:.6g} s ({self.flip_time / info.time_unit:.4g} √(l/g))"
        else:
            flip = "none by t_max" if np.isinf(self.flip_time) else "not computed"
        extra = "".join(f"<br>{name} = {value:.6g}" for name, value in self.layers.items())
        return (
            f"θ1 = {self.theta1:.6f} rad<br>θ2 = {self.theta2:.6f} rad<br>"
            f"flip time = {flip}<br>status = {self.status_name}{extra}"
        )


class MapView:
    """A store as the explorer sees it; `reload()` after the map has changed.

    Over a sweep, the map at `index` along its leading dimensions (the first map by default).
    """

    def __init__(self, location: StoreLocation, index: tuple[int, ...] = ()) -> None:
        self.location = location
        self.index = index
        self.reload()

    def reload(self) -> None:
        """Open the store again: its levels, job, layers and when it last gained a tile."""
        self.advanced: datetime | None = last_advanced(self.location)
        self.sweep: Sweep | None = open_sweep(self.location)
        self._arrays = zarr.open_group(
            open_store(self.location).zarr_root(read_only=True), mode="r"
        )
        if self.sweep is None:
            self.index = ()
            self.levels = open_levels(self.location)
            self.root = self.levels[0]
            self.info: MapInfo = read_map_info(self.root)
            self.layers = find_layers(self.root)
            return
        self.layers = find_layers(self.sweep.dataset, self.sweep.dims)
        self.select(self.index or self.sweep.first)

    def select(self, index: tuple[int, ...]) -> None:
        """Show the sweep's map at `index` (a pyramid is one map's: a sweep's has none)."""
        assert self.sweep is not None
        self.root, self.info = self.sweep.map_at(index)
        self.levels = [self.root]
        self.index = index

    def colour_scale(self, scheme: Scheme) -> ColourScale:
        """The map's colour scale; over a sweep, the one its maps share."""
        if self.sweep is not None:
            return self.sweep.colour_scale(scheme)
        return self.info.colour_scale(scheme)

    def changed(self) -> bool:
        """Whether the store gained tiles since it was opened (a run is writing it)."""
        return last_advanced(self.location) != self.advanced

    def layer(self, name: str) -> Layer:
        return next((layer for layer in self.layers if layer.name == name), self.layers[0])

    def pending_fraction(self) -> float:
        """Fraction of the map's tiles not computed yet, from the status chunks present."""
        if self.sweep is not None:
            plan = plan_tiles(self.info.job.grid)
            return 1.0 - len(done_tiles(self.location, plan, self.index)) / len(plan)
        status = self._arrays["status"]
        shape = zip(status.shape, status.chunks, strict=True)
        chunks = math.prod(math.ceil(n / c) for n, c in shape)
        return 1.0 - status.nchunks_initialized / chunks

    def picture(
        self,
        window: Window,
        width: int,
        height: int,
        scale: ColourScale,
        layer: str = "flip_time",
        island: bool = False,
    ) -> tuple[npt.NDArray[np.uint8], int]:
        """RGBA rows bottom (low θ2) to top of a window at width x height px, and the level used.

        Pixels outside the map are grey, as not computed.
        """
        frame = Frame(window, width, height)
        try:
            if layer == "flip_time":
                picture = render_frame(
                    self.levels, frame, self.info, scale, island, in_memory_cells=IN_MEMORY_CELLS
                )
                level = _level_of(self.levels, picture.frame)
                return picture.rgba[::-1], level
            return _shade_layer(self.root[layer], frame, self.layer(layer)), 0
        except WindowError:  # the window lies off the map
            rgba = np.empty((height, width, 4), np.uint8)
            rgba[...] = PENDING_RGBA
            return rgba, 0
        except ValueError:
            # datashader cannot resample a window only a cell or two across, which a live zoom
            # reaches at once: each pixel is then the stored cell holding its centre.
            if layer != "flip_time" or not self._finer_than_cells(window, width, height):
                raise
            return self._upsampled(window, width, height, scale), 0

    def _finer_than_cells(self, window: Window, width: int, height: int) -> bool:
        (rows, cols), extent = self.info.shape, self.info.extent
        return (window.theta1[1] - window.theta1[0]) / width < (
            extent.theta1[1] - extent.theta1[0]
        ) / cols and (window.theta2[1] - window.theta2[0]) / height < (
            extent.theta2[1] - extent.theta2[0]
        ) / rows

    def _upsampled(
        self, window: Window, width: int, height: int, scale: ColourScale
    ) -> npt.NDArray[np.uint8]:
        """A window finer than the cells: each pixel the stored cell holding its centre, read
        from the few cells in view alone (no island boundary drawn)."""
        (rows, cols), extent = self.info.shape, self.info.extent
        index = []
        for (low, high), (lo, hi), n, px in (
            (window.theta1, extent.theta1, cols, width),
            (window.theta2, extent.theta2, rows, height),
        ):
            centres = low + (np.arange(px) + 0.5) * ((high - low) / px)
            index.append(np.floor((centres - lo) / ((hi - lo) / n)).astype(np.int64))
        cols_at, rows_at = index
        inside_c = (cols_at >= 0) & (cols_at < cols)
        inside_r = (rows_at >= 0) & (rows_at < rows)
        rgba = np.empty((height, width, 4), np.uint8)
        rgba[...] = PENDING_RGBA
        if inside_c.any() and inside_r.any():
            c0, c1 = cols_at[inside_c].min(), cols_at[inside_c].max() + 1
            r0, r1 = rows_at[inside_r].min(), rows_at[inside_r].max() + 1
            block = shade_times(
                self._arrays["flip_time"][(*self.index, slice(r0, r1), slice(c0, c1))], scale
            )
            picked = block[np.ix_(rows_at[inside_r] - r0, cols_at[inside_c] - c0)]
            rgba[np.ix_(np.flatnonzero(inside_r), np.flatnonzero(inside_c))] = picked
        return rgba

    def cell(self, theta1: float, theta2: float) -> Cell | None:
        """The stored cell whose area holds (θ1, θ2), read from its chunk alone; None: off it."""
        index = []
        for dim, value in (("theta2", theta2), ("theta1", theta1)):
            centres = self.root[dim].values
            step = (centres[-1] - centres[0]) / max(1, len(centres) - 1) or 1.0
            i = int(round((value - centres[0]) / step))
            if not 0 <= i < len(centres):
                return None
            index.append(i)
        row, col = index
        at = (*self.index, row, col)
        others = {layer.name: float(self._arrays[layer.name][at]) for layer in self.layers[1:]}
        return Cell(
            row=row,
            col=col,
            theta1=float(self.root["theta1"].values[col]),
            theta2=float(self.root["theta2"].values[row]),
            flip_time=float(self._arrays["flip_time"][at]),
            status=int(self._arrays["status"][at]),
            layers=others,
        )


def _level_of(levels: list[xr.Dataset], frame: Frame) -> int:
    from pipeline.pictures import choose_level

    chosen = choose_level(levels, frame)
    return next(i for i, level in enumerate(levels) if level is chosen)


def _shade_layer(array: xr.DataArray, frame: Frame, layer: Layer) -> npt.NDArray[np.uint8]:
    """A layer's mean value per pixel through a linear palette; NaN grey, inf black."""
    source = overlapping_cells(array, frame.window)
    if source.size <= IN_MEMORY_CELLS:
        source = source.load()
    values = source.data.astype(np.float32)
    lib = da if isinstance(values, da.Array) else np
    bands = xr.DataArray(
        lib.stack(
            [
                lib.where(lib.isfinite(values), values, np.nan),
                lib.isinf(values).astype(np.float32),
                lib.isnan(values).astype(np.float32),
            ]
        ),
        dims=("band", "theta2", "theta1"),
        coords={"theta1": source["theta1"], "theta2": source["theta2"]},
    )
    out = frame_canvas(frame).raster(bands, agg="mean", interpolate="nearest")
    mean, infinite, pending = np.asarray(out.values)
    if out["theta2"].values[0] > out["theta2"].values[-1]:
        mean, infinite, pending = mean[::-1], infinite[::-1], pending[::-1]
    palette = np.array(
        [[int(h[i : i + 2], 16) for i in (1, 3, 5)] for h in colorcet.palette[LAYER_CMAP]]
    )
    lo, hi = layer.span or (0.0, 1.0)
    scaled = (np.nan_to_num(mean, nan=lo) - lo) / ((hi - lo) or 1.0)
    index = np.clip((scaled * len(palette)).astype(np.intp), 0, len(palette) - 1)
    rgba = np.empty(mean.shape + (4,), np.uint8)
    rgba[..., :3] = palette[index]
    rgba[..., 3] = 255
    rgba[np.nan_to_num(infinite, nan=0.0) > 0.5] = NO_FLIP_RGBA
    rgba[np.nan_to_num(pending, nan=1.0) >= 0.5] = PENDING_RGBA
    return rgba
