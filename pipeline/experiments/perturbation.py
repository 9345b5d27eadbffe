"""The seed's perturbation experiment: two pendulums started ε apart, how fast they part, and
an animation of both swinging.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
from matplotlib.figure import Figure
from PIL import Image, ImageDraw

import kernels
from pipeline.errors import UserError

__all__ = [
    "Divergence",
    "FitError",
    "diverge",
    "fit_growth_rate",
    "plot_divergence",
    "state_separation",
    "swing_frames",
    "write_swing_gif",
]


class FitError(UserError, ValueError):
    """The run is too short, or the offset too large, to fit a growth rate."""


@dataclass(frozen=True)
class Divergence:
    """Two pendulums started ε apart: sampled times (s), their separation and its growth."""

    times: npt.NDArray[np.float64]
    separation: npt.NDArray[np.float64]  # dimensionless: angles in rad, rates times sqrt(l/g)
    growth_rate: float  # 1/s, the fitted exponent: a Lyapunov estimate
    fit_window: tuple[float, float]  # s
    intercept: float  # ln separation at t = 0 of the fit


def state_separation(
    a: npt.NDArray[np.float64], b: npt.NDArray[np.float64], unit: float
) -> npt.NDArray[np.float64]:
    """Distance between states (…, 4) = θ1, θ2 (rad), ω1, ω2 (rad/s), rates scaled by unit (s)."""
    scale = np.array([1.0, 1.0, unit, unit])
    return np.sqrt((((a - b) * scale) ** 2).sum(axis=-1))


def fit_growth_rate(
    times: npt.NDArray[np.float64], separation: npt.NDArray[np.float64], saturation: float = 1.0
) -> tuple[float, float, tuple[float, float]]:
    """(rate 1/s, intercept, (t0, t1)): least squares of ln separation over the growth phase.

    The phase ends where the separation first reaches `saturation` (it saturates at the size of
    the attractor, of order 1 rad); it starts after the first tenth of it, past the transient while
    the perturbation turns into the growing direction.
    """
    above = np.flatnonzero(separation >= saturation)
    end = above[0] if len(above) else len(times) - 1
    start = end // 10
    if end - start < 3:
        raise FitError("the separation saturates too early to fit a growth rate")
    t, y = times[start : end + 1], np.log(np.maximum(separation[start : end + 1], 1e-300))
    rate, intercept = np.polyfit(t, y, 1)
    return float(rate), float(intercept), (float(t[0]), float(t[-1]))


def diverge(
    physics: kernels.Pendulum,
    epsilon: float = 0.01,
    t_end: float = 20.0,
    theta: tuple[float, float] = (math.pi / 2, math.pi / 2),
    dt: float = 0.01,
    saturation: float = 1.0,
) -> Divergence:
    """Integrate from (θ1, θ2) and (θ1, θ2 + ε) at rest and fit how fast they part."""
    times = np.arange(0.0, t_end + dt / 2, dt)
    states = kernels.simulate([theta[0], theta[0]], [theta[1], theta[1] + epsilon], times, physics)
    separation = state_separation(states[0], states[1], physics.time_unit())
    rate, intercept, window = fit_growth_rate(times, separation, saturation)
    return Divergence(times, separation, rate, window, intercept)


def plot_divergence(divergence: Divergence, physics: kernels.Pendulum, path: str | Path) -> Path:
    """Separation over time on a log axis with the fitted exponential; a PNG."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    d = divergence
    unit = physics.time_unit()
    figure = Figure(figsize=(6.4, 4.0), dpi=100, layout="constrained")
    axes = figure.add_subplot()
    axes.semilogy(d.times, d.separation, lw=1, label="separation")
    t = np.linspace(*d.fit_window, 50)
    axes.semilogy(
        t,
        np.exp(d.intercept + d.growth_rate * t),
        "r--",
        label=f"fit: λ = {d.growth_rate:.3g} /s = {d.growth_rate * unit:.3g} /√(l/g)",
    )
    axes.axvspan(*d.fit_window, color="0.9", zorder=0, label="growth phase (fit)")
    axes.set_xlabel("t (s)")
    axes.set_ylabel("state separation (rad; rates × √(l/g))")
    axes.legend(loc="lower right", fontsize="small")
    figure.savefig(path)
    return path


def _arm_points(
    states: npt.NDArray[np.float64], physics: kernels.Pendulum, centre: float, px_per_m: float
) -> list[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]]:
    """Image (x, y) over time of the two joints' ends: elbow, then tip."""
    l1, l2 = float(physics.length), physics.arm2[0]
    th1, th2 = states[..., 0], states[..., 1]
    x1, y1 = l1 * np.sin(th1), l1 * np.cos(th1)
    x2, y2 = x1 + l2 * np.sin(th2), y1 + l2 * np.cos(th2)
    # Image rows grow downwards, as does y = l cos θ for θ measured from the downward vertical.
    return [(centre + px_per_m * x, centre + px_per_m * y) for x, y in ((x1, y1), (x2, y2))]


def write_swing_gif(
    physics: kernels.Pendulum,
    path: str | Path,
    epsilon: float = 0.01,
    t_end: float = 20.0,
    frames: int = 200,
    size: int = 320,
    theta: tuple[float, float] = (math.pi / 2, math.pi / 2),
) -> Path:
    """GIF of both pendulums swinging (blue: unperturbed, orange: θ2 + ε), in real time."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    images = [
        Image.fromarray(rgb).quantize(colors=16)
        for rgb in swing_frames(physics, epsilon, t_end, frames, size, theta)
    ]
    duration = max(20, round(1000 * t_end / max(frames - 1, 1)))
    images[0].save(path, save_all=True, append_images=images[1:], duration=duration, loop=0)
    return path


def swing_frames(
    physics: kernels.Pendulum,
    epsilon: float = 0.01,
    t_end: float = 20.0,
    frames: int = 200,
    size: int = 320,
    theta: tuple[float, float] = (math.pi / 2, math.pi / 2),
) -> list[npt.NDArray[np.uint8]]:
    """RGB frames (size x size) of both pendulums at `frames` times over [0, t_end] s."""
    times = np.linspace(0.0, t_end, frames)
    states = kernels.simulate([theta[0], theta[0]], [theta[1], theta[1] + epsilon], times, physics)
    reach = float(physics.length) + physics.arm2[0]
    centre, px_per_m = size / 2, 0.45 * size / reach
    arms = [_arm_points(states[i], physics, centre, px_per_m) for i in range(2)]
    colours = [(40, 90, 220), (240, 130, 20)]
    images = []
    for k, t in enumerate(times):
        image = Image.new("RGB", (size, size), (255, 255, 255))
        draw = ImageDraw.Draw(image)
        for (p1, p2), colour in zip(arms, colours, strict=True):
            joints = [(centre, centre), (p1[0][k], p1[1][k]), (p2[0][k], p2[1][k])]
            draw.line(joints, fill=colour, width=3)
            for x, y in joints[1:]:
                draw.ellipse([x - 6, y - 6, x + 6, y + 6], fill=colour)
        draw.text((6, 6), f"t = {t:5.2f} s   eps = {epsilon:g} rad", fill=(0, 0, 0))
        images.append(np.asarray(image))
    return images
