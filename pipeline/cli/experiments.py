"""The experiment commands: the energetics map and the perturbation experiment (no store)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from pipeline.cli.options import CommandError, FormatOpt, FpsOpt, check_video
from pipeline.cli.progress import terminal

if TYPE_CHECKING:
    import kernels

__all__ = ["COMMANDS", "energetics", "perturbation"]

ModelOpt = Annotated[str, typer.Option(help="point (point masses) or rod (uniform rods).")]
GravityOpt = Annotated[float, typer.Option(help="Gravity (m/s²).")]
LengthOpt = Annotated[float, typer.Option(help="Arm length (m).")]
MassOpt = Annotated[float, typer.Option(help="Mass of each body (kg).")]
OutFolderOpt = Annotated[Path, typer.Option("--out", "-o", help="Folder for the outputs.")]


def _physics(model: str, g: float, length: float, mass: float) -> kernels.Pendulum:
    import kernels

    if model not in kernels.MODELS:
        raise CommandError(f"--model: expected point or rod, got {model!r}")
    for name, value in (("--g", g), ("--length", length), ("--mass", mass)):
        if not (math.isfinite(value) and value > 0):
            raise CommandError(f"{name}: must be a finite number > 0, got {value}")
    return kernels.Pendulum(model=model, g=g, length=length, mass=mass)


def energetics(
    model: ModelOpt = "point",
    pendulum: Annotated[str, typer.Option(help="second, first or either.")] = "second",
    g: GravityOpt = 9.81,
    length: LengthOpt = 1.0,
    mass: MassOpt = 1.0,
    out: OutFolderOpt = Path("renders"),
) -> None:
    """The energetics map: energy at rest over (θ1, θ2), the island and its boundary."""
    from pipeline.experiments import island_equation, plot_energetics

    physics = _physics(model, g, length, mass)
    if pendulum not in ("second", "first", "either"):
        raise CommandError(f"--pendulum: expected second, first or either, got {pendulum!r}")
    path = plot_energetics(physics, out / f"energetics-{model}-{pendulum}.png", pendulum)
    terminal().print(f"island boundary: {island_equation(physics, pendulum)}")
    terminal().print(f"wrote {path}")


def perturbation(
    epsilon: Annotated[float, typer.Option(help="Offset of the second start in θ2 (rad).")] = 0.01,
    model: ModelOpt = "point",
    t_end: Annotated[float, typer.Option(help="Length of the run (s).")] = 20.0,
    frames: Annotated[int, typer.Option(help="Frames of the animation.")] = 200,
    g: GravityOpt = 9.81,
    length: LengthOpt = 1.0,
    mass: MassOpt = 1.0,
    out: OutFolderOpt = Path("renders"),
    video_format: FormatOpt = "mp4",
    fps: FpsOpt = 30,
) -> None:
    """Two pendulums from θ1 = θ2 = π/2, one at θ2 + ε: animation, separation, Lyapunov fit."""
    from pipeline.experiments import diverge, plot_divergence, swing_frames, write_swing_gif
    from pipeline.pictures import write_mp4

    check_video(video_format, fps)

    physics = _physics(model, g, length, mass)
    if not 0 < abs(epsilon) < 1:
        raise CommandError(f"--epsilon: expected 0 < |ε| < 1 rad, got {epsilon}")
    if frames < 2 or not (math.isfinite(t_end) and t_end > 0):
        raise CommandError("--frames must be at least 2 and --t-end a finite number > 0")
    divergence = diverge(physics, epsilon, t_end)
    tag = f"{model}-eps{epsilon:g}"
    plot = plot_divergence(divergence, physics, out / f"perturbation-{tag}-separation.png")
    if video_format == "gif":  # in real time, as the seed's
        gif = write_swing_gif(physics, out / f"perturbation-{tag}.gif", epsilon, t_end, frames)
    else:
        images = swing_frames(physics, epsilon, t_end, frames)
        gif = write_mp4(images, out / f"perturbation-{tag}.mp4", fps)
    unit = physics.time_unit()
    terminal().print(
        f"Lyapunov estimate: λ = {divergence.growth_rate:.3g} /s "
        f"({divergence.growth_rate * unit:.3g} per √(l/g)), fitted over "
        f"t = {divergence.fit_window[0]:.2f} to {divergence.fit_window[1]:.2f} s"
    )
    terminal().print(f"wrote {plot}\nwrote {gif}")


# (command, an example for its --help), registered by cli/app.py.
COMMANDS = [
    (energetics, "dpfractal energetics --model rod"),
    (perturbation, "dpfractal perturbation --epsilon 0.001"),
]
