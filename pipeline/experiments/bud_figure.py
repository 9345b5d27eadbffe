"""The buds figure: flip map | MEGNO map | Poincare sections of one bud start and one sea start.

The section is (θ1, ω1) at each pass of θ2 through 0 (mod 2π) upwards (ω2 > 0), from a dense
trajectory of `kernels.simulate`, each crossing located by linear interpolation between samples
1 ms apart. A quasi-periodic orbit draws closed curves (its torus cut by the section); a chaotic
one scatters over the energy surface.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import numpy.typing as npt
from matplotlib.colors import LogNorm, TwoSlopeNorm
from matplotlib.figure import Figure
from PIL import Image

import kernels
from pipeline.experiments.buds import BudReport

__all__ = ["plot_buds", "poincare_section"]


def poincare_section(
    physics: kernels.Pendulum, start: tuple[float, float], t_end: float, dt: float = 1e-3
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """(θ1 wrapped to (-π, π], ω1) at upward passes of θ2 through 0 mod 2π, from rest at start."""
    times = np.arange(0.0, t_end + dt / 2, dt)
    states = kernels.simulate([start[0]], [start[1]], times, physics)[0]
    phase = np.mod(states[:, 1] + math.pi, 2 * math.pi) - math.pi  # θ2 wrapped to [-π, π)
    up = (phase[:-1] < 0) & (phase[1:] >= 0) & (states[:-1, 3] > 0)
    idx = np.flatnonzero(up)
    w = -phase[idx] / (phase[idx + 1] - phase[idx])
    theta1 = states[idx, 0] + w * (states[idx + 1, 0] - states[idx, 0])
    omega1 = states[idx, 2] + w * (states[idx + 1, 2] - states[idx, 2])
    return np.mod(theta1 + math.pi, 2 * math.pi) - math.pi, omega1


def _extent(theta1: npt.NDArray, theta2: npt.NDArray) -> list[float]:
    h1, h2 = (theta1[1] - theta1[0]) / 2, (theta2[1] - theta2[0]) / 2
    return [theta1[0] - h1, theta1[-1] + h1, theta2[0] - h2, theta2[-1] + h2]


def plot_buds(
    report: BudReport,
    flip_time: npt.NDArray[np.floating],
    megno: npt.NDArray[np.floating],
    theta1: npt.NDArray[np.floating],
    theta2: npt.NDArray[np.floating],
    physics: kernels.Pendulum,
    bud_start: tuple[float, float],
    t_max: float,
    path: str | Path,
    section_time: float,
) -> tuple[Path, dict[str, tuple[float, float]]]:
    """Write the three-panel figure around the largest bud; returns it and the two starts (rad).

    The sea start is the flipping cell in view whose MEGNO is the median of those in view.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    bud = report.buds[0]
    pad1 = max(0.3, 0.6 * float(np.ptp(theta1[bud.cols])))
    pad2 = max(0.3, 0.6 * float(np.ptp(theta2[bud.rows])))
    cols = (theta1 >= theta1[bud.cols].min() - pad1) & (theta1 <= theta1[bud.cols].max() + pad1)
    rows = (theta2 >= theta2[bud.rows].min() - pad2) & (theta2 <= theta2[bud.rows].max() + pad2)
    t1, t2 = theta1[cols], theta2[rows]
    extent = _extent(t1, t2)
    view_time, view_megno = flip_time[rows][:, cols], megno[rows][:, cols]
    sea_r, sea_c = np.nonzero(np.isfinite(view_time))
    pick = int(np.argmin(np.abs(view_megno[sea_r, sea_c] - np.median(view_megno[sea_r, sea_c]))))
    starts = {"bud": bud_start, "sea": (float(t1[sea_c[pick]]), float(t2[sea_r[pick]]))}
    mask = np.zeros(flip_time.shape, dtype=float)
    mask[bud.rows, bud.cols] = 1.0

    figure = Figure(figsize=(13.5, 4.3), dpi=80, layout="constrained")
    left, middle, right = figure.subplots(1, 3)
    times = np.ma.masked_invalid(np.where(np.isinf(flip_time), np.nan, flip_time)[rows][:, cols])
    left.set_facecolor("black")
    image = left.imshow(
        times, origin="lower", extent=extent, cmap="plasma", norm=LogNorm(0.3, t_max),
        aspect="auto", interpolation="nearest",
    )  # fmt: skip
    figure.colorbar(image, ax=left, label="first flip time (s); black: none by t_max")
    left.set_title("flip map")
    shown = megno[rows][:, cols]
    image = middle.imshow(
        shown, origin="lower", extent=extent, cmap="RdBu_r", aspect="auto",
        norm=TwoSlopeNorm(report.threshold, 0.0, max(2 * report.threshold, np.nanmax(shown))),
        interpolation="nearest",
    )  # fmt: skip
    figure.colorbar(image, ax=middle, label=f"MEGNO <Y>({t_max:g} s); regular < {report.threshold}")
    middle.set_title(f"MEGNO map: bud {bud.regular:.1%} regular")
    for axes in (left, middle):
        axes.contour(t1, t2, mask[rows][:, cols], levels=[0.5], colors="lime", linewidths=0.8)
        axes.set_xlabel("θ1 (rad)")
        axes.set_ylabel("θ2 (rad)")
    inset = right.inset_axes((0.62, 0.04, 0.36, 0.36))
    for (name, start), colour in zip(starts.items(), ("tab:blue", "tab:red"), strict=True):
        section = poincare_section(physics, start, section_time)
        right.scatter(*section, s=2, color=colour, label=f"{name} start ({start[0]:.3f}, "
                      f"{start[1]:.3f})")  # fmt: skip
        if name == "bud":
            inset.scatter(*section, s=1, color=colour)
            inset.set_title("bud, enlarged", fontsize=7)
            inset.tick_params(labelsize=6)
        for axes in (left, middle):
            axes.plot(*start, marker="x", color=colour, markersize=9, markeredgewidth=2)
    for axes in (left, middle):
        axes.set_xlim(extent[0], extent[1])
        axes.set_ylim(extent[2], extent[3])
    right.set_xlabel("θ1 (rad) at θ2 = 0, ω2 > 0")
    right.set_ylabel("ω1 (rad/s)")
    right.set_title(f"Poincaré section over {section_time:g} s")
    right.legend(loc="upper left", fontsize=8, markerscale=4)
    figure.savefig(path)
    # A palette of 256 colours: a third of the bytes, no visible change (the docs keep it).
    with Image.open(path) as image:
        image.convert("RGB").quantize(256).save(path, optimize=True)
    return path, starts
