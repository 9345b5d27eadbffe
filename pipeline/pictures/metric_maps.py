"""Pictures of the stored chaos indicators: lyapunov, megno and flips, each with its own scale.

A metric map is rasterised from level 0 like the flip map (datashader's mean of the cells under
a pixel; at one cell per pixel the identity) and shaded by a `MetricScale`:
- megno: diverging about the regular/chaotic threshold (`REGULAR_MEGNO`): blues for regular
  orbits (<Y> from 0 to the threshold), reds for chaotic ones (up to lambda t / 2 of the sea);
- lyapunov: a sequential scale from 0 (regular) to the sea's largest exponents, 1/s;
- flips: log(1 + passes), black where the pendulum never passes over the top.
Cells not computed yet are grey, as in the flip map.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
import xarray as xr
from matplotlib import colormaps
from matplotlib.colors import Colormap, Normalize, SymLogNorm, TwoSlopeNorm
from matplotlib.figure import Figure

from pipeline.metrics import REGULAR_MEGNO
from pipeline.pictures.colours import NO_FLIP_RGBA, PENDING_RGBA
from pipeline.pictures.geometry import Frame, overlapping_cells
from pipeline.pictures.raster import frame_canvas

__all__ = ["METRIC_NAMES", "MetricScale", "metric_scale", "shade_metric", "write_metric_key"]

METRIC_NAMES = ("lyapunov", "megno", "flips")


@dataclass(frozen=True)
class MetricScale:
    """How one stored metric maps to colours: its name, value range, colormap and key label."""

    name: str
    lo: float
    hi: float
    cmap: str
    label: str

    def norm(self) -> Normalize:
        """The matplotlib norm of the scale (values to [0, 1])."""
        if self.name == "megno":
            return TwoSlopeNorm(vcenter=REGULAR_MEGNO, vmin=self.lo, vmax=self.hi)
        if self.name == "flips":
            return SymLogNorm(linthresh=1.0, vmin=self.lo, vmax=self.hi, base=10)
        return Normalize(self.lo, self.hi)

    def colormap(self) -> Colormap:
        """The matplotlib colormap of the scale."""
        return colormaps[self.cmap]


def metric_scale(name: str, values: npt.ArrayLike, t_max: float) -> MetricScale:
    """The scale for a metric, its top from the 99.5 % quantile of the values shown."""
    finite = np.asarray(values, dtype=np.float64)
    finite = finite[np.isfinite(finite)]
    top = float(np.quantile(finite, 0.995)) if finite.size else 1.0
    if name == "megno":
        return MetricScale(
            name, 0.0, max(top, 2 * REGULAR_MEGNO), "RdBu_r", f"MEGNO <Y>(t_max = {t_max:g} s)"
        )
    if name == "lyapunov":
        return MetricScale(
            name, 0.0, max(top, 1e-3), "inferno", "maximal Lyapunov exponent over [0, t_max] (1/s)"
        )
    if name == "flips":
        return MetricScale(
            name, 0.0, max(top, 1.0), "viridis", f"passes over the top by t_max = {t_max:g} s"
        )
    raise ValueError(f"metric: expected one of {METRIC_NAMES}, got {name!r}")


def aggregate_metric(array: xr.DataArray, frame: Frame) -> npt.NDArray[np.float64]:
    """Mean value per pixel of a frame (NaN where no computed cell), rows ascending in θ2."""
    source = overlapping_cells(array, frame.window).astype(np.float64).load()
    if array.name == "flips":
        source = source.where(source >= 0)  # -1: not computed
    out = frame_canvas(frame).raster(source, agg="mean", interpolate="nearest")
    values = np.asarray(out.values, dtype=np.float64)
    if out["theta2"].values[0] > out["theta2"].values[-1]:
        values = values[::-1]
    return values


def shade_metric(values: npt.NDArray[np.floating], scale: MetricScale) -> npt.NDArray[np.uint8]:
    """RGBA (…, 4) uint8: the scale's colours, grey where NaN (not computed)."""
    v = np.asarray(values, dtype=np.float64)
    pending = ~np.isfinite(v)
    rgba = (scale.colormap()(scale.norm()(np.where(pending, scale.lo, v))) * 255).astype(np.uint8)
    rgba[..., 3] = 255
    if scale.name == "flips":
        rgba[~pending & (v == 0)] = NO_FLIP_RGBA
    rgba[pending] = PENDING_RGBA
    return rgba


def write_metric_key(scale: MetricScale, path: str | Path) -> Path:
    """Write the colour key of a metric scale as a PNG."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure = Figure(figsize=(6.4, 1.5), dpi=100, layout="constrained")
    axes = figure.add_subplot()
    from matplotlib.cm import ScalarMappable

    bar = figure.colorbar(
        ScalarMappable(norm=scale.norm(), cmap=scale.colormap()), cax=axes, orientation="horizontal"
    )
    axes.set_xlabel(scale.label)
    if scale.name == "megno":
        bar.set_ticks(sorted({0.0, 2.0, REGULAR_MEGNO, round(scale.hi)}))
        axes.set_title(f"regular < {REGULAR_MEGNO:g} < chaotic   (grey: not computed)", fontsize=9)
    elif scale.name == "flips":
        axes.set_title("black: never passes over the top   (grey: not computed)", fontsize=9)
    else:
        axes.set_title("grey: not computed", fontsize=9)
    figure.savefig(path)
    return path
