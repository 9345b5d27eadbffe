"""The explore command: an interactive explorer over a store, in the browser."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import TYPE_CHECKING, Annotated

import typer

from pipeline.cli.options import CommandError, StoreArg, store_option
from pipeline.cli.progress import terminal
from pipeline.cli.stores import whether_a_store
from pipeline.errors import Interrupted

if TYPE_CHECKING:
    from distributed import Client

    from pipeline.explorer.sweep import Sweep
    from pipeline.pictures import Window
    from pipeline.store import StoreLocation

__all__ = ["COMMANDS", "explore"]


def explore(
    store: StoreArg,
    port: Annotated[int, typer.Option(help="Port on 127.0.0.1 (0: any free one).")] = 5006,
    browser: Annotated[
        bool, typer.Option("--browser/--no-browser", help="Open the page in a web browser.")
    ] = True,
    refresh: Annotated[
        float, typer.Option(help="Seconds between checks for tiles a running job has written.")
    ] = 2.0,
    size: Annotated[int, typer.Option(help="Longer side of the map on the page (px).")] = 600,
    window: Annotated[
        str | None, typer.Option(help="Open at this named zoom window of the job (its zooms:).")
    ] = None,
    compute: Annotated[
        bool,
        typer.Option(
            "--compute/--no-compute",
            help="Compute detail finer than the map (or past it) live on a dask cluster "
            "(never over a sweep: its stored maps alone).",
        ),
    ] = True,
    workers: Annotated[
        int | None,
        typer.Option(help="LocalCluster worker processes for live detail (default: CPUs - 1)."),
    ] = None,
    scheduler: Annotated[
        str | None, typer.Option(help="Use the dask scheduler at this address instead.")
    ] = None,
    cache_limit: Annotated[
        str, typer.Option(help="Size limit of the live-detail cache beside the map (e.g. 500M).")
    ] = "1G",
    map_values: Annotated[
        str | None,
        typer.Option(
            "--map",
            help="Of a sweep, open at this map: mass2=2 (or mass2=2,length2=0.5; default: the "
            "first value of each).",
        ),
    ] = None,
) -> None:
    """Pan and zoom the map in a browser, hover for a cell's values, click for its pendulum.

    Serves a Bokeh app on 127.0.0.1 until Ctrl-C or SIGTERM; it needs nothing from the network.
    Views finer than the stored cells are computed live on a dask cluster and cached beside
    the map (STORE.live.zarr), least recently used tiles dropped past --cache-limit.
    A sweep's store shows one map at a time, a slider per swept parameter, all maps on one
    colour scale; its stored maps alone (no live detail).
    """

    if not 0 <= port <= 65535:
        raise CommandError(f"--port: expected 0 to 65535, got {port}")
    if not refresh > 0:
        raise CommandError(f"--refresh: expected a positive number of seconds, got {refresh}")
    if not 16 <= size <= 4096:
        raise CommandError(f"--size: expected 16 to 4096 px, got {size}")
    if workers is not None and workers < 1:
        raise CommandError(f"--workers: expected at least 1, got {workers}")
    if workers is not None and scheduler is not None:
        raise CommandError("give one of --workers and --scheduler, not both")
    limit = _bytes(cache_limit)
    whether_a_store(store)
    from pipeline.explorer.sweep import open_sweep
    from pipeline.store import damaged_reads

    def started(url: str) -> None:
        terminal().print(f"explorer at {url}  (Ctrl-C stops it)")

    location = store_option(str(store), "STORE")
    with damaged_reads(str(store)):
        sweep = open_sweep(location)
        index = _map_index(store, sweep, map_values)
        start = _named_window(location, sweep, window)
        if sweep is not None and compute:
            # Live tiles are computed with one job's physics; a sweep's maps each have their own.
            terminal().print(f"{store} holds {sweep.summary}: the stored maps, no live detail")
            compute = False
        try:
            with _live_client(compute, workers, scheduler) as client:
                from pipeline.explorer import serve_explorer

                serve_explorer(
                    location,
                    port=port,
                    open_browser=browser,
                    refresh_s=refresh,
                    started=started,
                    size=size,
                    client=client,
                    start=start,
                    cache_limit=limit,
                    index=index,
                )
        except Interrupted as exc:
            # SIGTERM or Ctrl-C is how a server is stopped: no error line, the usual 128 + signal
            # (tests/test_explorer_cli.py::test_sigterm_stops_the_explorer_quietly).
            raise typer.Exit(128 + exc.signal_number) from None


_UNITS = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}


def _bytes(text: str) -> int:
    """A size such as 500M or 2G (powers of 1024) in bytes."""
    number, unit = text.strip().upper().removesuffix("B"), ""
    if number and number[-1] in _UNITS:
        number, unit = number[:-1], number[-1]
    try:
        value = float(number) * _UNITS[unit]
    except ValueError:
        value = -1.0
    if not value >= 2**20:
        raise CommandError(
            f"--cache-limit: expected a size of at least 1M (e.g. 500M), got {text!r}"
        )
    return int(value)


def _map_index(store: str, sweep: Sweep | None, text: str | None) -> tuple[int, ...]:
    """The map --map names along the sweep's dimensions (() for a store of one map)."""
    if text is None:
        return ()
    if sweep is None:
        raise CommandError(f"--map: {store} holds one map, not a sweep")
    from pipeline.explorer.sweep import parse_choice, pick_map

    try:
        return pick_map(sweep.axes, parse_choice(text))
    except ValueError as exc:
        raise CommandError(f"--map: {exc}") from None


def _named_window(store: StoreLocation, sweep: Sweep | None, name: str | None) -> Window | None:
    if name is None:
        return None
    from pipeline.pictures import open_map, read_map_info

    # A sweep's maps share their grid and the job's zooms: the first map's are all of theirs.
    info = read_map_info(open_map(store)) if sweep is None else sweep.map_at(sweep.first)[1]
    zooms = info.zooms
    if name not in zooms:
        known = ", ".join(sorted(zooms)) or "none"
        raise CommandError(f"--window: the job names no zoom window {name!r} (it has: {known})")
    return zooms[name]


@contextlib.contextmanager
def _live_client(
    compute: bool, workers: int | None, scheduler: str | None
) -> Iterator[Client | None]:
    """The dask client live detail runs on (None with --no-compute); its dashboard printed."""
    if not compute:
        yield None
        return
    import dask

    if scheduler is None:  # this machine's workers compute: a cold kernel compiled here, once
        from pipeline.compute.warmup import warm_up

        warm_up(["flip_times"], terminal().print, here=False)
    from pipeline.cluster_settings import Cluster
    from pipeline.compute.cluster import cluster_client, dashboard_link, local_cpus

    settings = (
        Cluster(scheduler=scheduler)
        if scheduler is not None
        else Cluster(workers=workers or max(1, local_cpus() - 1))
    )
    # The map's own reads stay in this process (threads): a client made the default dask
    # scheduler would ship every picture's array work to the cluster the tiles need
    # (tests/test_explorer_zoom.py::test_a_later_server_serves_a_viewed_link_from_the_cache).
    with cluster_client(settings) as client, dask.config.set(scheduler="threads"):
        link = dashboard_link(client)
        if link is not None:
            terminal().print(f"dask dashboard at {link}")
        yield client


COMMANDS = [(explore, "dpfractal explore out/seed-10M.zarr --port 5006")]
