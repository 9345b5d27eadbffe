"""What changes across a sweep, measured per map: the island, the flips, the regular fraction.

Pure: arrays in (the caller reads them from the store), numbers and a figure out. The island's
area is the exact one of PHYSICS.md, "The energy island": at rest a pendulum cannot flip where
P cos θ1 + Q cos θ2 > T (T = P − Q for the second pendulum, Q − P for the first, |P − Q| for
either), so at each θ1 the island is |θ2 − 2πk| < arccos((T − P cos θ1) / Q), and its area is
one integral over θ1 (composite Gauss–Legendre, 4,000 panels of 8 nodes: far below a cell).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
from matplotlib.figure import Figure

import kernels

__all__ = ["MapSummary", "island_area", "plot_sweep_summary", "summarise_map"]

_STATUS_FLIPPED, _STATUS_CANNOT_FLIP = 1, 3  # the store's status codes (pipeline.metrics)
_PANELS, _NODES = 4000, 8


def _island_height(
    theta1: npt.NDArray[np.float64], physics: kernels.Pendulum, pendulum: str, window2: tuple
) -> npt.NDArray[np.float64]:
    # The length of the island's θ2 section inside window2 at each θ1.
    *_, p, q = physics.coefficients()
    threshold = {"second": p - q, "first": q - p, "either": abs(p - q)}[pendulum]
    half = np.arccos(np.clip((threshold - p * np.cos(theta1)) / q, -1.0, 1.0))
    half = np.where((threshold - p * np.cos(theta1)) / q >= 1.0, 0.0, half)
    low, high = window2
    height = np.zeros_like(theta1)
    for k in range(math.floor((low - math.pi) / (2 * math.pi)), math.ceil(high / math.pi) + 1):
        centre = 2 * math.pi * k
        height += np.clip(np.minimum(high, centre + half) - np.maximum(low, centre - half), 0, None)
    return height


def island_area(
    physics: kernels.Pendulum,
    pendulum: str,
    window1: tuple[float, float],
    window2: tuple[float, float],
) -> float:
    """The exact area (rad²) of the energy island inside the window θ1 × θ2."""
    nodes, weights = np.polynomial.legendre.leggauss(_NODES)
    edges = np.linspace(window1[0], window1[1], _PANELS + 1)
    middle, half = (edges[1:] + edges[:-1]) / 2, (edges[1:] - edges[:-1]) / 2
    theta1 = (middle[:, None] + half[:, None] * nodes[None, :]).ravel()
    height = _island_height(theta1, physics, pendulum, window2).reshape(_PANELS, _NODES)
    return float(np.sum(half[:, None] * weights[None, :] * height))


@dataclass(frozen=True)
class MapSummary:
    """One map of a sweep, measured: island cells (from the exact area, and as stored), the
    fraction of cells that flip by t_max, their median flip time (s), the regular fraction."""

    label: str
    island_exact: float  # the exact area in cells (area / cell area)
    island_stored: int
    flipped: float
    median_flip_s: float
    regular: float | None  # fraction of cells with MEGNO below the regular threshold

    HEADER = ("map", "island exact", "island stored", "flipped", "median flip s", "regular")

    def cells(self) -> tuple[str, ...]:
        regular = "-" if self.regular is None else f"{self.regular:.1%}"
        return (
            self.label,
            f"{self.island_exact:,.1f}",
            f"{self.island_stored:,}",
            f"{self.flipped:.1%}",
            f"{self.median_flip_s:.3g}",
            regular,
        )


def summarise_map(
    label: str,
    physics: kernels.Pendulum,
    pendulum: str,
    windows: tuple[tuple[float, float], tuple[float, float]],
    status: npt.NDArray[np.integer],
    flip_time: npt.NDArray[np.floating],
    megno: npt.NDArray[np.floating] | None = None,
    regular_below: float = 2.5,
) -> MapSummary:
    """One map's measures from its (θ2, θ1) status and flip times (and MEGNO, if stored)."""
    status = np.asarray(status)
    n_rows, n_cols = status.shape
    cell = (windows[0][1] - windows[0][0]) * (windows[1][1] - windows[1][0]) / (n_rows * n_cols)
    flipped = status == _STATUS_FLIPPED
    times = np.asarray(flip_time, dtype=np.float64)[flipped]
    return MapSummary(
        label=label,
        island_exact=island_area(physics, pendulum, *windows) / cell,
        island_stored=int((status == _STATUS_CANNOT_FLIP).sum()),
        flipped=float(flipped.mean()),
        median_flip_s=float(np.median(times)) if times.size else math.nan,
        regular=None if megno is None else float(np.mean(np.asarray(megno) < regular_below)),
    )


def plot_sweep_summary(
    rows: Sequence[MapSummary], values: Sequence[float], name: str, path: str | Path
) -> Path:
    """The measures against one swept parameter's values (a 2-d sweep: one line per row of
    its grid, `values` the second parameter's); a PNG."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure = Figure(figsize=(9, 3.4), dpi=100, layout="constrained")
    island, flips, median = figure.subplots(1, 3)
    groups = [rows[k : k + len(values)] for k in range(0, len(rows), len(values))]
    for group in groups:
        tag = group[0].label.rpartition(", ")[0] if len(groups) > 1 else None
        island.plot(values, [r.island_exact for r in group], "-", label=f"exact {tag or ''}")
        island.plot(values, [r.island_stored for r in group], "o", label=f"stored {tag or ''}")
        flips.plot(values, [r.flipped for r in group], "o-", label="flipped " + (tag or ""))
        if all(r.regular is not None for r in group):
            flips.plot(values, [r.regular for r in group], "s--", label="regular " + (tag or ""))
        median.plot(values, [r.median_flip_s for r in group], "o-", label=tag)
    island.set_ylabel("island (cells)")
    flips.set_ylabel("fraction of cells")
    median.set_ylabel("median flip time (s)")
    for axes in (island, flips, median):
        axes.set_xlabel(name)
        if min(values) > 0 and max(values) / min(values) > 5:
            axes.set_xscale("log")
            axes.minorticks_off()  # the swept values themselves as ticks, uncluttered
        axes.set_xticks(list(values), [f"{value:g}" for value in values])
    island.legend(fontsize="small")
    flips.legend(fontsize="small")
    figure.savefig(path)
    return path
