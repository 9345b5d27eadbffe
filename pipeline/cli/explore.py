"""The explore command: an interactive explorer over a store, in the browser."""

from __future__ import annotations

from typing import Annotated

import typer

from pipeline.cli.options import CommandError, StoreArg, store_option
from pipeline.cli.progress import terminal
from pipeline.cli.stores import reads_store
from pipeline.errors import Interrupted

__all__ = ["COMMANDS", "explore"]


@reads_store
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
) -> None:
    """Pan and zoom the map in a browser, hover for a cell's values, click for its pendulum.

    Serves a Bokeh app on 127.0.0.1 until Ctrl-C or SIGTERM; it needs nothing from the network.
    """
    from pipeline.explorer import serve_explorer

    if not 0 <= port <= 65535:
        raise CommandError(f"--port: expected 0 to 65535, got {port}")
    if not refresh > 0:
        raise CommandError(f"--refresh: expected a positive number of seconds, got {refresh}")
    if not 16 <= size <= 4096:
        raise CommandError(f"--size: expected 16 to 4096 px, got {size}")
    location = store_option(str(store), "STORE")

    def started(url: str) -> None:
        terminal().print(f"explorer at {url}  (Ctrl-C stops it)")

    try:
        serve_explorer(
            location, port=port, open_browser=browser, refresh_s=refresh, started=started, size=size
        )
    except Interrupted as exc:
        # SIGTERM or Ctrl-C is how a server is stopped: no error line, the usual 128 + signal
        # (tests/test_explorer_cli.py::test_sigterm_stops_the_explorer_quietly).
        raise typer.Exit(128 + exc.signal_number) from None


COMMANDS = [(explore, "dpfractal explore out/seed-10M.zarr --port 5006")]
