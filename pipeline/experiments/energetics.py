"""The seed's energetics map: the energy at rest over (θ1, θ2), the island and its boundary."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

import kernels

__all__ = ["energy_at_rest", "island_equation", "plot_energetics"]

_PI_TICKS = (np.arange(-4, 5) * np.pi / 4, ["-π", "", "-π/2", "", "0", "", "π/2", "", "π"])


def energy_at_rest(
    theta1: npt.ArrayLike, theta2: npt.ArrayLike, physics: kernels.Pendulum
) -> npt.NDArray[np.float64]:
    """Energy (J) of a start at rest at angles θ1, θ2 (rad)."""
    return kernels.energy(theta1, theta2, 0.0, 0.0, physics)


def island_equation(physics: kernels.Pendulum, pendulum: str = "second") -> str:
    """The island's boundary as an equation in cos θ1 and cos θ2 (Q normalised to 1)."""
    *_, p, q = physics.coefficients()
    threshold = {"second": p - q, "first": q - p, "either": abs(p - q)}[pendulum]
    return f"{p / q:.3g} cos θ1 + cos θ2 = {threshold / q:.3g}"


def plot_energetics(
    physics: kernels.Pendulum, path: str | Path, pendulum: str = "second", n: int = 401
) -> Path:
    """Figure of the energy at rest over (θ1, θ2) with the island and its boundary; a PNG."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    theta = np.linspace(-np.pi, np.pi, n)
    theta1, theta2 = np.meshgrid(theta, theta)
    energy = energy_at_rest(theta1, theta2, physics)
    margin = kernels.island_margin(theta1, theta2, physics, pendulum=pendulum)
    figure = Figure(figsize=(6.4, 5.2), dpi=100, layout="constrained")
    axes = figure.add_subplot()
    mesh = axes.pcolormesh(theta, theta, energy, cmap="viridis", shading="nearest")
    figure.colorbar(mesh, ax=axes, label="energy at rest (J)")
    # Hatch the island, where the flip is energetically impossible.
    axes.contourf(theta, theta, margin, levels=[0, np.inf], colors="none", hatches=["//"])
    axes.contour(theta, theta, margin, levels=[0], colors="white", linewidths=1.5)
    boundary = Line2D([], [], color="white", lw=1.5, label=island_equation(physics, pendulum))
    axes.legend(handles=[boundary], loc="upper right", fontsize="small", facecolor="0.6")
    axes.set_xticks(*_PI_TICKS)
    axes.set_yticks(*_PI_TICKS)
    axes.set_xlabel("θ1 (rad)")
    axes.set_ylabel("θ2 (rad)")
    axes.set_aspect("equal")
    axes.set_title(
        f"Energetics ({physics.model} model): hatched, the {pendulum}\n"
        "pendulum has too little energy ever to flip",
        fontsize="medium",
    )
    figure.savefig(path)
    return path
