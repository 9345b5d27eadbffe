"""Picture commands of `dpfractal`: render, pyramid, zoom, energetics, perturbation, evolution.

Thin typer wrappers: they parse options, call `render`, `pyramid` and `experiments`, report
what they wrote, and turn expected failures into a one-line message and exit status 2.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from pipeline.store import StoreError

# datashader, xarray, dask.array and matplotlib cost seconds to import: they are imported inside
# the commands that draw, so `dpfractal run` and `status` start without them.
if TYPE_CHECKING:
    import xarray as xr

    from pipeline.colours import ColourScale
    from pipeline.config import Job
    from pipeline.render import MapInfo, Window
    from pipeline.scheduler import RunSummary

console = Console(highlight=False, soft_wrap=True)
error_console = Console(highlight=False, soft_wrap=True, stderr=True)

DEFAULT_SIZES = [512, 1024, 2048]

StoreArg = Annotated[Path, typer.Argument(help="A dpfractal zarr store (a folder).")]
OutOpt = Annotated[
    Path | None,
    typer.Option("--out", "-o", help="Folder for the images (default: renders/ beside the store)."),
]
SchemeOpt = Annotated[
    str,
    typer.Option(help="Colours: log (flip time, log scale), linear, or heyl (Heyl's bands)."),
]
CmapOpt = Annotated[str, typer.Option(help="A colorcet palette name for the log/linear schemes.")]
SpanOpt = Annotated[
    tuple[float, float] | None,
    typer.Option(help="Flip times (s) at the two ends of the palette (default: √(l/g) to t_max)."),
]
IslandOpt = Annotated[bool, typer.Option("--island", help="Draw the energy island's boundary.")]


class CommandError(Exception):
    """An expected failure: shown as one line, exit status 2."""


@contextmanager
def _errors() -> Iterator[None]:
    try:
        yield
    # ValueError covers ConfigError and bad windows; StoreError also covers StoreLocked,
    # StoreMismatch and render's own (a subclass).
    except (CommandError, StoreError, ValueError, FileNotFoundError) as exc:
        error_console.print(f"[red]error:[/red] {exc}")
        raise typer.Exit(2) from None


def _progress() -> Progress:
    return Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=console,
        transient=True,
        disable=not console.is_terminal,
    )


def _scale(info: MapInfo, scheme: str, cmap: str, span: tuple[float, float] | None) -> ColourScale:
    from pipeline.colours import SCHEMES

    if scheme not in SCHEMES:
        raise CommandError(f"--scheme: expected one of {', '.join(SCHEMES)}, got {scheme!r}")
    if span is not None and None in span:  # typer gives (None, None) for an absent tuple
        span = None
    return info.colour_scale(scheme, cmap, span)


def _parse_window(theta1: tuple[str, str], theta2: tuple[str, str]) -> Window:
    from pipeline.config import parse_angle
    from pipeline.render import Window

    return Window(
        (parse_angle(theta1[0]), parse_angle(theta1[1])),
        (parse_angle(theta2[0]), parse_angle(theta2[1])),
    )


def _default_out(store: Path, out: Path | None) -> Path:
    return out if out is not None else store.resolve().parent / "renders"


def _open(store: Path) -> tuple[list[xr.Dataset], MapInfo]:
    from pipeline.pyramid import open_levels
    from pipeline.render import read_map_info

    levels = open_levels(store)
    return levels, read_map_info(levels[0])


def render(
    store: StoreArg,
    out: OutOpt = None,
    size: Annotated[
        list[int] | None,
        typer.Option(
            help="Longer side (px) of a whole-map image; repeat (default: 512 1024 2048)."
        ),
    ] = None,
    native: Annotated[bool, typer.Option(help="Also render at one pixel per stored cell.")] = True,
    scheme: SchemeOpt = "log",
    cmap: CmapOpt = "bmy",
    span: SpanOpt = None,
    island: IslandOpt = False,
    zoom: Annotated[
        str | None, typer.Option(help="Render this zoom window of the job at full resolution.")
    ] = None,
    theta1: Annotated[
        tuple[str, str] | None,
        typer.Option(help="Explicit window along θ1 (rad; 'pi/2' etc. allowed), with --theta2."),
    ] = None,
    theta2: Annotated[
        tuple[str, str] | None, typer.Option(help="Explicit window along θ2.")
    ] = None,
) -> None:
    """Render the flip-time map of a store to PNGs (plus a colour key), through datashader."""
    with _errors():
        levels, info = _open(store)
        scale = _scale(info, scheme, cmap, span)
        window, label = _choose_window(info, zoom, theta1, theta2)
        # A window renders at full stored resolution unless sizes are asked for.
        sizes = list(size) if size else ([] if label else DEFAULT_SIZES)
        _write_renders(
            store, levels, info, scale, out, sizes, native or bool(label), island, window, label
        )


def _write_renders(
    store: Path,
    levels: list[xr.Dataset],
    info: MapInfo,
    scale: ColourScale,
    out: Path | None,
    sizes: list[int],
    native: bool,
    island: bool,
    window: Window | None = None,
    label: str | None = None,
) -> None:
    from pipeline.legend import write_legend
    from pipeline.render import (
        Frame,
        cells_window,
        fit_size,
        preload,
        render_frame,
        window_cells,
        write_png,
    )

    cells = window_cells(levels[0], window) if window is not None else levels[0]
    window = cells_window(cells) if window is not None else info.extent
    shape = cells["flip_time"].shape
    frames = [Frame(window, *fit_size(shape, s)) for s in sizes if s < max(shape)]
    for skipped in sorted({s for s in sizes if s >= max(shape)}):
        console.print(f"size {skipped}: not below the {max(shape)} cells in view; see native")
    if native:
        frames.append(Frame(window, *fit_size(shape, None)))
    frames = list(dict.fromkeys(frames))  # sizes that round alike are made once
    folder = _default_out(store, out)
    stem = Path(store).resolve().name.removesuffix(".zarr")
    tag = f"-{label}" if label else ""
    levels = preload(levels, frames)
    with _progress() as progress:
        task = progress.add_task("rendering", total=len(frames))
        for frame in frames:
            picture = render_frame(levels, frame, info, scale, island=island)
            name = f"{stem}{tag}-{scale.scheme}-{frame.width}x{frame.height}.png"
            path = write_png(picture.rgba, folder / name)
            progress.advance(task)
            console.print(f"wrote {path}  ({picture.pending_pixels:.1%} of pixels not computed)")
    legend = write_legend(scale, info.t_max, folder / f"{stem}-legend-{scale.scheme}.png")
    console.print(f"wrote {legend}")
    # Level 0 is in memory when a frame needed it: this reads nothing more then.
    pending = float(window_cells(levels[0], window)["flip_time"].isnull().mean())
    console.print(f"{pending:.2%} of the cells in view are not computed yet (shown grey)")


def _choose_window(
    info: MapInfo,
    zoom: str | None,
    theta1: tuple[str, str] | None,
    theta2: tuple[str, str] | None,
) -> tuple[Window | None, str | None]:
    explicit = [w for w in (theta1, theta2) if w is not None and None not in w]
    if zoom is not None and explicit:
        raise CommandError("give either --zoom or --theta1/--theta2, not both")
    if zoom is not None:
        if zoom not in info.zooms:
            known = ", ".join(sorted(info.zooms)) or "none"
            raise CommandError(f"--zoom: the store's job has no zoom {zoom!r} (it has: {known})")
        return info.zooms[zoom], zoom
    if len(explicit) == 1:
        raise CommandError("give both --theta1 and --theta2 for an explicit window")
    if explicit:
        window = _parse_window(*explicit)
        label = "window-" + "_".join(f"{v:.4g}" for v in (*window.theta1, *window.theta2))
        return window, label
    return None, None


def pyramid(
    store: StoreArg,
    tiles: Annotated[
        bool, typer.Option(help="Also write an XYZ PNG tile tree {z}/{x}/{y}.png (256 px).")
    ] = False,
    out: OutOpt = None,
    scheme: SchemeOpt = "log",
    cmap: CmapOpt = "bmy",
    span: SpanOpt = None,
    island: IslandOpt = False,
) -> None:
    """Write the multiscale pyramid into the store (groups 1, 2, ...) and, optionally, tiles."""
    from pipeline.pyramid import max_zoom, plan_levels, plan_tiles, write_pyramid, write_tiles

    with _errors():
        _, info = _open(store)
        with _progress() as progress:
            task = progress.add_task("pyramid levels", total=len(plan_levels(info.shape)))
            count = write_pyramid(store, progress=lambda _: progress.advance(task))
        console.print(f"wrote {count} pyramid levels into {store}")
        if tiles:
            levels, info = _open(store)
            scale = _scale(info, scheme, cmap, span)
            folder = _default_out(store, out) / "tiles"
            top = max_zoom(info.shape)
            total = sum(len(plan_tiles(info.extent, z)) for z in range(top + 1))
            with _progress() as progress:
                task = progress.add_task("tiles", total=total)
                written = write_tiles(
                    levels,
                    info,
                    scale,
                    folder,
                    island=island,
                    progress=lambda n: progress.update(task, completed=n),
                )
            console.print(f"wrote {written} tiles (zoom 0 to {top}) under {folder}")


ModelOpt = Annotated[str, typer.Option(help="point (point masses) or rod (uniform rods).")]
GravityOpt = Annotated[float, typer.Option(help="Gravity (m/s²).")]
LengthOpt = Annotated[float, typer.Option(help="Arm length (m).")]
MassOpt = Annotated[float, typer.Option(help="Mass of each body (kg).")]


def _physics(model: str, g: float, length: float, mass: float) -> dict:
    if model not in ("point", "rod"):
        raise CommandError(f"--model: expected point or rod, got {model!r}")
    for name, value in (("--g", g), ("--length", length), ("--mass", mass)):
        if not value > 0:
            raise CommandError(f"{name}: must be > 0, got {value}")
    return {"model": model, "g": g, "length": length, "mass": mass}


def energetics(
    model: ModelOpt = "point",
    pendulum: Annotated[str, typer.Option(help="second, first or either.")] = "second",
    g: GravityOpt = 9.81,
    length: LengthOpt = 1.0,
    mass: MassOpt = 1.0,
    out: Annotated[Path, typer.Option("--out", "-o", help="Folder for the figure.")] = Path(
        "renders"
    ),
) -> None:
    """The energetics map: energy at rest over (θ1, θ2), the island and its boundary."""
    from pipeline.experiments import island_equation, plot_energetics

    with _errors():
        physics = _physics(model, g, length, mass)
        if pendulum not in ("second", "first", "either"):
            raise CommandError(f"--pendulum: expected second, first or either, got {pendulum!r}")
        path = plot_energetics(physics, out / f"energetics-{model}-{pendulum}.png", pendulum)
        console.print(f"island boundary: {island_equation(physics, pendulum)}")
        console.print(f"wrote {path}")


def perturbation(
    epsilon: Annotated[float, typer.Option(help="Offset of the second start in θ2 (rad).")] = 0.01,
    model: ModelOpt = "point",
    t_end: Annotated[float, typer.Option(help="Length of the run (s).")] = 20.0,
    frames: Annotated[int, typer.Option(help="Frames of the animation.")] = 200,
    g: GravityOpt = 9.81,
    length: LengthOpt = 1.0,
    mass: MassOpt = 1.0,
    out: Annotated[Path, typer.Option("--out", "-o", help="Folder for the outputs.")] = Path(
        "renders"
    ),
) -> None:
    """Two pendulums from θ1 = θ2 = π/2, one at θ2 + ε: animation, separation, Lyapunov fit."""
    from pipeline.experiments import diverge, plot_divergence, write_swing_gif

    with _errors():
        physics = _physics(model, g, length, mass)
        if not 0 < abs(epsilon) < 1:
            raise CommandError(f"--epsilon: expected 0 < |ε| < 1 rad, got {epsilon}")
        if frames < 2 or not t_end > 0:
            raise CommandError("--frames must be at least 2 and --t-end > 0")
        divergence = diverge(physics, epsilon, t_end)
        tag = f"{model}-eps{epsilon:g}"
        plot = plot_divergence(divergence, physics, out / f"perturbation-{tag}-separation.png")
        gif = write_swing_gif(physics, out / f"perturbation-{tag}.gif", epsilon, t_end, frames)
        unit = math.sqrt(length / g)
        console.print(
            f"Lyapunov estimate: λ = {divergence.growth_rate:.3g} /s "
            f"({divergence.growth_rate * unit:.3g} per √(l/g)), fitted over "
            f"t = {divergence.fit_window[0]:.2f} to {divergence.fit_window[1]:.2f} s"
        )
        console.print(f"wrote {plot}\nwrote {gif}")


def evolution(
    store: StoreArg,
    frames: Annotated[int, typer.Option(help="Frames: horizons t_k = k t_max / frames.")] = 40,
    size: Annotated[int, typer.Option(help="Longer side of the frames (px).")] = 512,
    scheme: SchemeOpt = "log",
    cmap: CmapOpt = "bmy",
    span: SpanOpt = None,
    out: OutOpt = None,
) -> None:
    """Animate the map as the horizon grows, from the stored map alone (no integration)."""
    from pipeline.experiments import evolution_frames, write_gif
    from pipeline.render import Frame, aggregate_map, choose_level, fit_size

    with _errors():
        if frames < 1:
            raise CommandError(f"--frames: expected at least 1, got {frames}")
        levels, info = _open(store)
        scale = _scale(info, scheme, cmap, span)
        frame = Frame(info.extent, *fit_size(info.shape, min(size, max(info.shape))))
        classes, u = aggregate_map(choose_level(levels, frame)["flip_time"], frame, scale)
        horizons = [info.t_max * (k + 1) / frames for k in range(frames)]
        images = [image[::-1] for image in evolution_frames(classes, u, scale, horizons)]
        stem = Path(store).resolve().name.removesuffix(".zarr")
        path = write_gif(
            images,
            _default_out(store, out) / f"{stem}-evolution-{scheme}.gif",
            captions=[f"flipped by t = {t:.3g} s" for t in horizons],
        )
        console.print(f"wrote {path} ({frames} frames up to t_max = {info.t_max:g} s)")


def zoom(
    store: StoreArg,
    name: Annotated[str, typer.Argument(help="A zoom window named in the store's job.")],
    resolution: Annotated[int, typer.Option(help="Cells along θ1 of the new map.")] = 512,
    workers: Annotated[
        int | None,
        typer.Option(
            min=0,
            help="Local worker processes; 0 computes here (default: the job's cluster, its "
            "scheduler included).",
        ),
    ] = None,
    scheme: SchemeOpt = "log",
    island: IslandOpt = False,
    out: OutOpt = None,
) -> None:
    """Compute a zoom window afresh at a new resolution (its own store), then render it."""
    from pipeline.config import load_job
    from pipeline.store import saved_job

    with _errors():
        _, info = _open(store)
        if name not in info.zooms:
            known = ", ".join(sorted(info.zooms)) or "none"
            raise CommandError(f"the store's job has no zoom {name!r} (it has: {known})")
        if resolution < 1:
            raise CommandError(f"--resolution: expected a positive number, got {resolution}")
        window = info.zooms[name]
        job = saved_job(store)
        aspect = (window.theta2[1] - window.theta2[0]) / (window.theta1[1] - window.theta1[0])
        rows = max(1, round(resolution * aspect))
        config = job.model_dump(mode="json")
        config["grid"] |= {
            "theta1": list(window.theta1),
            "theta2": list(window.theta2),
            "resolution": [resolution, rows],
            "tile": [min(resolution, 256), min(rows, 256)],
        }
        stem = Path(store).resolve().name.removesuffix(".zarr")
        config["store"] = str(Path(store).resolve().parent / f"{stem}-{name}-{resolution}.zarr")
        config["zooms"] = {}
        zoom_job = load_job(config)
        console.print(f"computing {resolution} x {rows} cells of {name!r} into {zoom_job.store}")
        summary = _run_zoom(zoom_job, workers)
        if summary.tasks == 0:
            console.print(f"{zoom_job.store} was already complete")
        else:
            console.print(f"computed {summary.computed:,} cells in {summary.wall_s:.1f} s")
        levels, info = _open(zoom_job.store)
        scale = _scale(info, scheme, "bmy", None)
        _write_renders(
            zoom_job.store, levels, info, scale, _default_out(store, out), [], True, island
        )


def _run_zoom(job: Job, workers: int | None) -> RunSummary:
    """Run a job on the job's scheduler, a LocalCluster of `workers`, or here (workers 0).

    Without --workers the job's cluster settings decide; a job without any computes here.
    """
    from pipeline.cli import ClusterUnreachable, cluster_client  # cli imports this module
    from pipeline.config import Cluster
    from pipeline.progress import RichProgress
    from pipeline.scheduler import run_job

    if workers is not None:
        cluster = Cluster(workers=workers)
    elif job.cluster.scheduler is not None:
        cluster = job.cluster
    else:
        cluster = Cluster(workers=job.cluster.workers or 0)
    try:
        with cluster_client(cluster) as client, RichProgress(job.store.name, console=console) as p:
            return run_job(job, client=client, progress=p)  # type: ignore[arg-type]
    except ClusterUnreachable as exc:
        raise CommandError(str(exc)) from None


def register(app: typer.Typer) -> None:
    """Add the picture commands to the `dpfractal` app."""
    app.command(epilog="Example: dpfractal render out/seed.zarr --size 1024 --island")(render)
    app.command(epilog="Example: dpfractal pyramid out/seed.zarr --tiles")(pyramid)
    app.command(epilog="Example: dpfractal zoom out/seed.zarr bud --resolution 1024")(zoom)
    app.command(epilog="Example: dpfractal energetics --model rod")(energetics)
    app.command(epilog="Example: dpfractal perturbation --epsilon 0.001")(perturbation)
    app.command(epilog="Example: dpfractal evolution out/seed.zarr --frames 60")(evolution)
