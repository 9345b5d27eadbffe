"""Options shared by several commands, and the error a command raises for a bad one."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from pipeline.errors import UserError
from pipeline.locations import Location, parse_location

__all__ = [
    "VIDEO_FORMATS",
    "CertaintyOpt",
    "CmapOpt",
    "CommandError",
    "FormatOpt",
    "FpsOpt",
    "IslandOpt",
    "OutOpt",
    "SchedulerOpt",
    "SchemeOpt",
    "SpanOpt",
    "StoreArg",
    "WorkersOpt",
    "ZoomNameArg",
    "check_certainty",
    "check_video",
    "store_option",
]


class CommandError(UserError):
    """A bad option or argument: one line, exit status 2."""


def store_option(text: str, option: str = "--store") -> Location:
    """A --store value as a location (an absolute Path, or an object-store URL)."""
    try:
        return parse_location(text)
    except ValueError as exc:
        raise CommandError(f"{option}: {exc}") from None


SchedulerOpt = Annotated[
    str | None,
    typer.Option("--scheduler", help="Address of a running dask scheduler, e.g. tcp://host:8786."),
]
WorkersOpt = Annotated[
    int | None,
    typer.Option(
        "--workers",
        min=0,
        help="Worker processes of a local cluster; 0 computes in this process, without dask "
        "(default: the job's cluster; its `workers: auto` computes a small job here).",
    ),
]
ZoomNameArg = Annotated[str, typer.Argument(help="A zoom window named in the store's job.")]
StoreArg = Annotated[
    str, typer.Argument(help="A dpfractal store: a folder, or an s3:// (gs://, az://) URL.")
]
OutOpt = Annotated[
    Path | None,
    typer.Option(
        "--out",
        "-o",
        help="Folder for the images (default: renders/ beside a local store; ./renders for a URL).",
    ),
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
CertaintyOpt = Annotated[
    bool, typer.Option("--certainty", help="Grey the cells the certainty layer flags.")
]
FormatOpt = Annotated[str, typer.Option("--format", help="mp4 (H.264, 30 fps by default) or gif.")]
FpsOpt = Annotated[int, typer.Option(help="Frames per second of an MP4.")]
VIDEO_FORMATS = ("mp4", "gif")


def check_video(video_format: str, fps: int) -> None:
    """CommandError for an animation format or frame rate the writers cannot take."""
    if video_format not in VIDEO_FORMATS:
        raise CommandError(f"--format: expected mp4 or gif, got {video_format!r}")
    if not 1 <= fps <= 240:
        raise CommandError(f"--fps: expected 1 to 240, got {fps}")


def check_certainty(
    store: Location | str,
    levels: list[Any],
    certainty: bool,
    t_max: float | None,
    metric: str,
) -> None:
    """CommandError unless --certainty can be drawn: a layer in the store, the flip map, its
    own horizon (the flags were computed at the stored t_max).
    """
    if not certainty:
        return
    if "certainty" not in levels[0]:
        raise CommandError(
            f"--certainty: {store} holds no certainty layer "
            "(compute it with `metrics: [flip_time, certainty]` in the job)"
        )
    if t_max is not None or metric != "flip_time":
        raise CommandError("--certainty: drawn on the flip map at its stored horizon only")
