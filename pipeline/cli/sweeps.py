"""The sweep commands: status of a sweep's maps, sweep-summary (what changes, measured) and
sweep-video (an MP4 across a 1-d sweep)."""

from __future__ import annotations

from datetime import datetime
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from pipeline.cli.progress import terminal
from pipeline.cli.stores import whether_a_store

if TYPE_CHECKING:
    from pipeline.config import Job

__all__ = ["COMMANDS", "sweep_status"]


def sweep_status(job: Job) -> None:
    """`dpfractal status` of a sweep: tiles done per map and overall, and the driver's state."""
    from pipeline.store import done_tiles, is_locked, job_store, last_advanced
    from pipeline.sweep_maps import map_jobs, map_label
    from pipeline.tiling import plan_tiles

    plan = plan_tiles(job.grid)
    maps = map_jobs(job)
    n_rows, n_cols = job.grid.shape
    lines, tiles_done, complete = [], 0, 0
    for index, _ in maps:
        done = len(done_tiles(job_store(job), plan, index))
        tiles_done += done
        complete += done == len(plan)
        lines.append(f"  {map_label(job, index)}: {done} / {len(plan)} tiles")
    total = len(plan) * len(maps)
    advanced = last_advanced(job_store(job))
    if tiles_done == total:
        state = "complete"
    elif is_locked(job_store(job)):
        state = "running (a driver holds the store)"
    else:
        state = f"incomplete, no driver (`dpfractal resume {job.store}` continues it)"
    ago = None if advanced is None else (datetime.now().astimezone() - advanced).total_seconds()
    when = "never" if advanced is None else f"{advanced:%Y-%m-%d %H:%M:%S} ({ago:.0f} s ago)"
    dims = " x ".join(f"{len(values)} {key}" for key, values in (job.sweep or {}).items())
    say = terminal().print
    say(f"store: {job.store}")
    say(
        f"sweep: {dims}; each map {n_cols} x {n_rows} cells, {job.flip.pendulum} pendulum, "
        f"t_max {job.flip.t_max} s, hash {job.result_hash()[:12]}"
    )
    say(f"maps: {complete} / {len(maps)} complete")
    for line in lines:
        say(line)
    say(f"tiles: {tiles_done} / {total} done ({tiles_done / total:.1%})")
    say(f"state: {state}")
    say(f"last advanced: {when}")


def sweep_summary(
    store: Annotated[str, typer.Argument(help="A sweep's store (path).")],
    plot: Annotated[
        Path | None,
        typer.Option("--plot", help="The figure's PNG (default: STORE's name + -summary.png)."),
    ] = None,
) -> None:
    """Per map of a sweep: the island's exact area against its stored cells, the fraction
    flipping by t_max, the median flip time, and (with chaos metrics) the regular fraction."""
    whether_a_store(store)
    from pipeline.errors import UserError
    from pipeline.experiments.sweep_summary import MapSummary, plot_sweep_summary, summarise_map
    from pipeline.metrics import REGULAR_MEGNO
    from pipeline.pictures.sweeps import read_maps
    from pipeline.store import saved_job

    job = saved_job(store)
    if job.sweep is None:
        raise UserError(f"{store} holds one map, not a sweep: `dpfractal buds` measures it")
    rows = []
    for one in read_maps(job):
        megno = one.cells["megno"].values if "megno" in one.cells else None
        windows = (one.job.grid.theta1, one.job.grid.theta2)
        physics, rule = one.job.physics.pendulum(), one.job.flip.pendulum
        status, times = one.cells["status"].values, one.cells["flip_time"].values
        rows.append(
            summarise_map(one.label, physics, rule, windows, status, times, megno, REGULAR_MEGNO)
        )
    widths = [max(len(r.cells()[k]) for r in rows) for k in range(len(MapSummary.HEADER))]
    widths = [max(w, len(h)) for w, h in zip(widths, MapSummary.HEADER, strict=True)]
    say = terminal().print
    say("  ".join(h.rjust(w) for h, w in zip(MapSummary.HEADER, widths, strict=True)))
    for row in rows:
        say("  ".join(c.rjust(w) for c, w in zip(row.cells(), widths, strict=True)))
    target = plot if plot is not None else Path(f"{str(job.store).rstrip('/')}-summary.png")
    key, values = list(job.sweep.items())[-1]
    plot_sweep_summary(rows, values, key.rpartition(".")[2], target)
    say(f"wrote {target}")


def sweep_video(
    store: Annotated[str, typer.Argument(help="A 1-d sweep's store (path).")],
    out: Annotated[
        Path | None, typer.Option(help="Folder of the video (default: renders/ beside STORE).")
    ] = None,
    fps: Annotated[int, typer.Option(help="Frames per second of the MP4.")] = 30,
    seconds: Annotated[float, typer.Option(help="How long each map is shown (s).")] = 1.0,
    scheme: Annotated[str, typer.Option(help="Colour scheme: log, linear or heyl.")] = "log",
    cmap: Annotated[str, typer.Option(help="A colorcet palette name.")] = "bmy",
) -> None:
    """An MP4 across a 1-d sweep: each map on one colour scale, labelled with its value."""
    whether_a_store(store)
    from pipeline.cli.options import CommandError, check_video
    from pipeline.cli.stores import default_out, stem
    from pipeline.pictures import SCHEMES
    from pipeline.pictures.sweeps import read_maps, shared_scale, write_sweep_video
    from pipeline.store import saved_job

    check_video("mp4", fps)
    if not 0 < seconds <= 60:
        raise CommandError(f"--seconds: expected a time in (0, 60] s, got {seconds}")
    if scheme not in SCHEMES:
        raise CommandError(f"--scheme: expected one of {', '.join(SCHEMES)}, got {scheme!r}")
    job = saved_job(store)
    if job.sweep is None or len(job.sweep) != 1:
        raise CommandError(f"{store}: sweep-video runs across a sweep of one parameter")
    try:
        scale = shared_scale(read_maps(job), scheme, cmap)  # type: ignore[arg-type]
    except ValueError as exc:
        raise CommandError(f"--{exc}") from None
    target = default_out(store, out) / f"{stem(store)}-sweep.mp4"
    path, frames = write_sweep_video(job, target, scale, fps, seconds)
    maps = len(next(iter(job.sweep.values())))
    terminal().print(f"wrote {path} ({frames} frames, {maps} maps)")


# (command, an example for its --help), registered by cli/app.py.
COMMANDS = [
    (sweep_summary, "dpfractal sweep-summary out/sweep-mass-ratio.zarr"),
    (sweep_video, "dpfractal sweep-video out/sweep-mass-ratio.zarr --seconds 0.5"),
]
