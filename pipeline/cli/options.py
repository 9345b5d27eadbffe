"""Options shared by several commands, and the error a command raises for a bad one."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from pipeline.errors import UserError

__all__ = [
    "CmapOpt",
    "CommandError",
    "IslandOpt",
    "OutOpt",
    "SchedulerOpt",
    "SchemeOpt",
    "SpanOpt",
    "StoreArg",
    "WorkersOpt",
]


class CommandError(UserError):
    """A bad option or argument: one line, exit status 2."""


SchedulerOpt = Annotated[
    str | None,
    typer.Option("--scheduler", help="Address of a running dask scheduler, e.g. tcp://host:8786."),
]
WorkersOpt = Annotated[
    int | None,
    typer.Option(
        "--workers",
        min=0,
        help="Worker processes of a local cluster; 0 computes in this process, without dask.",
    ),
]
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
