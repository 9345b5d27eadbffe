"""The picture commands: render, pyramid and evolution, over a stored map.

Thin typer wrappers: they parse options, call `pipeline.pictures`, and report what they wrote.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from pipeline.angles import parse_angle
from pipeline.cli.options import (
    CertaintyOpt,
    CmapOpt,
    CommandError,
    FormatOpt,
    FpsOpt,
    IslandOpt,
    OutOpt,
    SchemeOpt,
    SpanOpt,
    StoreArg,
    check_certainty,
    check_video,
)
from pipeline.cli.progress import step_bar, terminal
from pipeline.cli.reports import say_sizes_skipped
from pipeline.cli.stores import colour_scale, default_out, open_store_map, reads_store, stem
from pipeline.locations import Location

# datashader, xarray, dask.array and matplotlib cost seconds to import: they are imported inside
# the commands that draw, so `dpfractal run` and `status` start without them.
if TYPE_CHECKING:
    import xarray as xr

    from pipeline.pictures import ColourScale, MapInfo, Window

__all__ = ["COMMANDS", "write_renders"]

DEFAULT_SIZES = [512, 1024, 2048]


def window_from_options(theta1: tuple[str, str], theta2: tuple[str, str]) -> Window:
    """The window of --theta1 and --theta2 (rad; 'pi/2' etc. allowed)."""
    from pipeline.pictures import Window

    try:
        angles = [parse_angle(value) for value in (*theta1, *theta2)]
    except ValueError as exc:
        raise CommandError(f"--theta1/--theta2: {exc}") from None
    return Window((angles[0], angles[1]), (angles[2], angles[3]))


@reads_store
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
    t_max: Annotated[
        float | None,
        typer.Option(
            "--t-max", help="Show the map at a shorter horizon (s): no integration needed."
        ),
    ] = None,
    metric: Annotated[
        str,
        typer.Option(help="The stored array to draw: flip_time, lyapunov, megno or flips."),
    ] = "flip_time",
    certainty: CertaintyOpt = False,
) -> None:
    """Render the flip-time map (or another stored metric) of a store to PNGs, plus a key."""
    levels, info = open_store_map(store)
    check_certainty(store, levels, certainty, t_max, metric)
    if t_max is not None:
        if metric != "flip_time":
            raise CommandError("--t-max: only the flip map has shorter horizons to show")
        from pipeline.pictures import at_shorter_horizon

        try:
            levels, info = at_shorter_horizon(levels, info, t_max)
        except ValueError as exc:
            raise CommandError(f"--t-max: {exc}") from None
    window, label = _choose_window(info, zoom, theta1, theta2)
    # A window renders at full stored resolution unless sizes are asked for.
    sizes = list(size) if size else ([] if label else DEFAULT_SIZES)
    native = native or bool(label)
    if metric != "flip_time":
        from pipeline.cli.chaos import write_metric_renders

        write_metric_renders(store, levels, info, metric, out, sizes, native, window, label)
        return
    scale = colour_scale(info, scheme, cmap, span)
    write_renders(store, levels, info, scale, out, sizes, native, island, window, label, certainty)


def write_renders(
    store: Location | str,
    levels: list[xr.Dataset],
    info: MapInfo,
    scale: ColourScale,
    out: Path | None,
    sizes: list[int],
    native: bool,
    island: bool,
    window: Window | None = None,
    label: str | None = None,
    certainty: bool = False,
) -> None:
    """Render whole-map (or window) PNGs at the sizes asked for (flags greyed), plus the key."""
    from pipeline.pictures import (
        Frame,
        cells_window,
        fit_size,
        preload,
        render_frame,
        window_cells,
        write_legend,
        write_png,
    )

    cells = window_cells(levels[0], window) if window is not None else levels[0]
    window = cells_window(cells) if window is not None else info.extent
    shape = cells["flip_time"].shape
    frames = [Frame(window, *fit_size(shape, s)) for s in sizes if s < max(shape)]
    say_sizes_skipped(sizes, max(shape), native)
    if native:
        frames.append(Frame(window, *fit_size(shape, None)))
    frames = list(dict.fromkeys(frames))  # sizes that round alike are made once
    folder = default_out(store, out)
    base = stem(store)
    tag = (f"-{label}" if label else "") + ("-certainty" if certainty else "")
    flags = levels[0]["certainty"] if certainty else None
    levels = preload(levels, frames)
    with step_bar() as progress:
        task = progress.add_task("rendering", total=len(frames))
        for frame in frames:
            picture = render_frame(levels, frame, info, scale, island=island, certainty=flags)
            name = f"{base}{tag}-{scale.scheme}-{frame.width}x{frame.height}.png"
            path = write_png(picture.rgba, folder / name)
            progress.advance(task)
            terminal().print(f"wrote {path}  ({picture.pending_pixels:.1%} of pixels not computed)")
    legend = write_legend(scale, info.t_max, folder / f"{base}-legend-{scale.scheme}.png")
    terminal().print(f"wrote {legend}")
    # Level 0 is in memory when a frame needed it: this reads nothing more then.
    pending = float(window_cells(levels[0], window)["flip_time"].isnull().mean())
    terminal().print(f"{pending:.2%} of the cells in view are not computed yet (shown grey)")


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
        window = window_from_options(*explicit)
        label = "window-" + "_".join(f"{v:.4g}" for v in (*window.theta1, *window.theta2))
        return window, label
    return None, None


@reads_store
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
    """Write the multiscale pyramid into the store (groups 1, 2, ..., described for OME-Zarr 0.5
    readers such as napari too) and, optionally, tiles."""
    from pipeline.pictures import max_zoom, plan_levels, plan_xyz_tiles, write_pyramid, write_tiles

    _, info = open_store_map(store)
    with step_bar() as progress:
        task = progress.add_task("pyramid levels", total=len(plan_levels(info.shape)))
        count = write_pyramid(store, progress=lambda _: progress.advance(task))
    terminal().print(f"wrote {count} pyramid levels into {store}")
    if tiles:
        levels, info = open_store_map(store)
        scale = colour_scale(info, scheme, cmap, span)
        folder = default_out(store, out) / "tiles"
        top = max_zoom(info.shape)
        total = sum(len(plan_xyz_tiles(info.extent, z)) for z in range(top + 1))
        with step_bar() as progress:
            task = progress.add_task("tiles", total=total)
            written = write_tiles(
                levels,
                info,
                scale,
                folder,
                island=island,
                progress=lambda n: progress.update(task, completed=n),
            )
        terminal().print(f"wrote {written} tiles (zoom 0 to {top}) under {folder}")


@reads_store
def evolution(
    store: StoreArg,
    frames: Annotated[
        int,
        typer.Option(help="Frames: horizons t_k = k t_max / frames, or log-spaced (--spacing)."),
    ] = 40,
    size: Annotated[int, typer.Option(help="Longer side of the frames (px).")] = 512,
    scheme: SchemeOpt = "log",
    cmap: CmapOpt = "bmy",
    span: SpanOpt = None,
    out: OutOpt = None,
    video_format: FormatOpt = "mp4",
    fps: FpsOpt = 30,
    spacing: Annotated[
        str,
        typer.Option(
            help="linear, or log: horizons spaced evenly in log t from the map's first horizon "
            "(for a map extended over decades)."
        ),
    ] = "linear",
) -> None:
    """Animate the map as the horizon grows, from the stored map alone (no integration)."""
    from pipeline.pictures import (
        Frame,
        aggregate_map,
        captioned,
        choose_level,
        evolution_frames,
        evolution_horizons,
        fit_size,
        write_gif,
        write_mp4,
    )

    if frames < 1:
        raise CommandError(f"--frames: expected at least 1, got {frames}")
    check_video(video_format, fps)
    levels, info = open_store_map(store)
    scale = colour_scale(info, scheme, cmap, span)
    frame = Frame(info.extent, *fit_size(info.shape, min(size, max(info.shape))))
    classes, u = aggregate_map(choose_level(levels, frame)["flip_time"], frame, scale)
    rungs = [rung.get("t_max") for rung in levels[0].attrs.get("horizons", [])]
    try:
        horizons = evolution_horizons(info, frames, spacing, rungs[0] if rungs else None)
    except ValueError as exc:
        raise CommandError(f"--spacing: {exc}") from None
    images = [image[::-1] for image in evolution_frames(classes, u, scale, horizons)]
    captions = [f"flipped by t = {t:.3g} s" for t in horizons]
    target = default_out(store, out) / f"{stem(store)}-evolution-{scheme}.{video_format}"
    if video_format == "gif":
        path = write_gif(images, target, captions=captions)
    else:
        path = write_mp4(
            [captioned(i, c) for i, c in zip(images, captions, strict=True)], target, fps
        )
    terminal().print(f"wrote {path} ({frames} frames up to t_max = {info.t_max:g} s)")


# (command, an example for its --help), registered by cli/app.py.
COMMANDS = [
    (render, "dpfractal render out/seed.zarr --size 1024 --island"),
    (pyramid, "dpfractal pyramid out/seed.zarr --tiles"),
    (evolution, "dpfractal evolution out/seed.zarr --frames 60"),
]
