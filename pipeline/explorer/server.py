"""Serve the explorer on 127.0.0.1 with Bokeh's own server, scripts from the installed package."""

from __future__ import annotations

import functools
import logging
import socket
import webbrowser
from collections.abc import Callable
from typing import TYPE_CHECKING

from bokeh.application import Application
from bokeh.application.handlers.function import FunctionHandler
from bokeh.document import Document
from bokeh.server.server import Server
from bokeh.settings import settings

from pipeline.explorer.app import MAP_PX, Explorer
from pipeline.explorer.cache import CACHE_LIMIT, LiveCache, live_cache_path
from pipeline.explorer.live import LiveTiles
from pipeline.explorer.view import MapView
from pipeline.pictures import Window
from pipeline.store import StoreLocation

if TYPE_CHECKING:
    from distributed import Client

__all__ = ["REFRESH_S", "serve_explorer"]

log = logging.getLogger(__name__)

REFRESH_S = 2.0  # how often a page checks whether a run has written new tiles


def _free_port(host: str) -> int:
    with socket.socket() as probe:
        probe.bind((host, 0))
        return int(probe.getsockname()[1])


def serve_explorer(
    location: StoreLocation,
    port: int = 5006,
    open_browser: bool = True,
    refresh_s: float = REFRESH_S,
    started: Callable[[str], None] | None = None,
    host: str = "127.0.0.1",
    size: int = MAP_PX,
    client: Client | None = None,
    start: Window | None = None,
    cache_limit: int = CACHE_LIMIT,
    index: tuple[int, ...] = (),
) -> None:
    """Serve the explorer over a store until interrupted; `started(url)` hears when it is up.

    Port 0 picks a free one. The store is opened once first, so a path that is no store fails
    here (StoreError) rather than in the browser. With a dask `client`, views finer than the
    map (or past it) get live detail computed there, shared by every page and cached beside
    the map (up to `cache_limit` bytes); `start` is the window a page without a link opens at,
    and over a sweep `index` the map (pipeline.explorer.sweep).
    """
    info = MapView(location).info
    live = None
    if client is not None:
        where = live_cache_path(location)
        cache = None if where is None else LiveCache(where, info.job.result_hash(), cache_limit)
        live = LiveTiles(client, info.job, cache)
    # Bokeh's server serves BokehJS from the package by default, unless BOKEH_RESOURCES says
    # "cdn": the page must work offline whatever the environment says.
    settings.resources.set_value("server")
    port = port or _free_port(host)

    def make_document(doc: Document) -> None:
        Explorer(doc, location, refresh_s, size, live=live, start=start, index=index)

    server = Server(
        {"/": Application(FunctionHandler(functools.partial(make_document)))},
        address=host,
        port=port,
        allow_websocket_origin=[f"{host}:{port}", f"localhost:{port}"],
        num_procs=1,
    )
    server.start()
    url = f"http://{host}:{port}/"
    if started is not None:
        started(url)
    if open_browser:
        server.io_loop.add_callback(webbrowser.open, url)
    try:
        server.io_loop.start()
    finally:
        server.stop()
        if live is not None:
            live.close()
