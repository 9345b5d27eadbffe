"""How the picture commands open a store and name what they write."""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pipeline.cli.options import CommandError, store_option
from pipeline.locations import Location, location_name

if TYPE_CHECKING:
    import xarray as xr

    from pipeline.pictures import ColourScale, MapInfo

__all__ = [
    "colour_scale",
    "default_out",
    "draw_sweep",
    "open_store_map",
    "reads_store",
    "stem",
    "whether_a_store",
]


def whether_a_store(text: str) -> None:
    """CommandError for a local path with nothing at it, before zarr and numba are imported.

    The message is the picture code's for it (`pictures.open_map`); a mistyped path answers at
    once (tests/test_startup.py). Anything that exists, and URLs, are left to the store code.
    """
    location = store_option(str(text), "STORE")
    if isinstance(location, Path) and not location.exists():
        raise CommandError(f"{location}: no such store")


def reads_store(command: Callable[..., None]) -> Callable[..., None]:
    """A picture command whose undecodable chunks are StoreDamaged (exit 3), naming its store."""

    @functools.wraps(command)
    def run(store: str, *args: Any, **kwargs: Any) -> None:
        whether_a_store(store)
        from pipeline.store import damaged_reads  # zarr: when the command runs, not for --help

        with damaged_reads(str(store)):
            if _holds_sweep(store):  # a family of maps: render draws it, the others refuse
                _sweep_instead(command.__name__, store, kwargs)
                return
            command(store, *args, **kwargs)

    return run


def colour_scale(
    info: MapInfo, scheme: str, cmap: str, span: tuple[float, float] | None
) -> ColourScale:
    """The map's colour scale for the options, or CommandError naming the bad one."""
    from pipeline.pictures import SCHEMES

    if scheme not in SCHEMES:
        raise CommandError(f"--scheme: expected one of {', '.join(SCHEMES)}, got {scheme!r}")
    if span is not None and None in span:  # typer gives (None, None) for an absent tuple
        span = None
    try:
        return info.colour_scale(scheme, cmap, span)
    except ValueError as exc:  # "cmap: ..." or "span: ...": name the option
        raise CommandError(f"--{exc}") from None


def default_out(store: Location | str, out: Path | None) -> Path:
    """--out, else renders/ beside a local store (in the current folder for an object store)."""
    if out is not None:
        return out
    location = store_option(str(store), "STORE")
    return location.parent / "renders" if isinstance(location, Path) else Path("renders")


def stem(store: Location | str) -> str:
    """The store's name without `.zarr`: the stem of its image names."""
    return location_name(store_option(str(store), "STORE")).removesuffix(".zarr")


def open_store_map(store: Location | str) -> tuple[list[xr.Dataset], MapInfo]:
    """The store's pyramid levels (level 0 first) and what its job says."""
    from pipeline.pictures import open_levels, read_map_info

    levels = open_levels(store)
    return levels, read_map_info(levels[0])


def _holds_sweep(store: Location | str) -> bool:
    from pipeline.store import StoreError, open_store
    from pipeline.store.layout import read_attributes

    try:
        config = read_attributes(open_store(store_option(str(store), "STORE"))).get("config")
    except StoreError:
        return False  # not a dpfractal store: the command's own reader says why
    return isinstance(config, dict) and config.get("sweep") is not None


def _sweep_instead(command: str, store: Location | str, options: dict[str, Any]) -> None:
    if command != "render" or options.get("metric", "flip_time") != "flip_time":
        raise CommandError(
            f"{store} holds a sweep of maps: `dpfractal render` draws them (flip times), "
            f"`dpfractal explore` shows them one by one and `dpfractal sweep-summary` measures "
            f"them; {command} takes one map"
        )
    # Options that pick a part of one map: a sweep renders every map whole.
    for name in ("zoom", "theta1", "theta2", "t_max", "certainty", "island"):
        value = options.get(name)
        if value and not (isinstance(value, tuple) and None in value):
            flag = name.replace("_", "-")
            raise CommandError(f"--{flag}: {store} holds a sweep, rendered map by map, whole")
    draw_sweep(store, options.get("out"), options["scheme"], options["cmap"], options["span"])


def draw_sweep(store: Location | str, out: Path | None, scheme: str, cmap: str, span: Any) -> None:
    """One PNG per map of a sweep on a shared colour scale, and a contact sheet of them all,
    labelled with their values."""
    from pipeline.cli.progress import terminal
    from pipeline.pictures import SCHEMES
    from pipeline.pictures.sweeps import read_maps, shared_scale, write_sweep_renders
    from pipeline.store import saved_job

    job = saved_job(store_option(str(store), "STORE"))
    if scheme not in SCHEMES:
        raise CommandError(f"--scheme: expected one of {', '.join(SCHEMES)}, got {scheme!r}")
    span = None if span is None or None in span else span
    try:
        scale = shared_scale(read_maps(job), scheme, cmap, span)  # type: ignore[arg-type]
    except ValueError as exc:
        raise CommandError(f"--{exc}") from None
    for path in write_sweep_renders(job, default_out(store, out), stem(store), scale):
        terminal().print(f"wrote {path}")
