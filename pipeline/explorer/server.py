"""Serve the explorer on 127.0.0.1 with Bokeh's own server, scripts from the installed package."""

from __future__ import annotations

import functools
import logging
import socket
import webbrowser
from collections.abc import Callable

from bokeh.application import Application
from bokeh.application.handlers.function import FunctionHandler
from bokeh.document import Document
from bokeh.server.server import Server
from bokeh.settings import settings

from pipeline.explorer.app import MAP_PX, Explorer
from pipeline.explorer.view import MapView
from pipeline.store import StoreLocation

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
) -> None:
    """Serve the explorer over a store until interrupted; `started(url)` hears when it is up.

    Port 0 picks a free one. The store is opened once first, so a path that is no store fails
    here (StoreError) rather than in the browser.
    """
    MapView(location)
    # Bokeh's server serves BokehJS from the package by default, unless BOKEH_RESOURCES says
    # "cdn": the page must work offline whatever the environment says.
    settings.resources.set_value("server")
    port = port or _free_port(host)

    def make_document(doc: Document) -> None:
        Explorer(doc, location, refresh_s, size)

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
