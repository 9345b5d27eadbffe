"""The explorer: a Bokeh server app over a store, to pan and zoom the map at any depth, read the
cell under the pointer, and watch a clicked start's pendulum swing.

Every script and style the page loads comes from the installed Bokeh package, served by the app
itself (no CDN), so it works with no network:

    from pipeline.explorer import serve_explorer
    serve_explorer("out/seed-10M.zarr", port=5006)
"""

__all__ = ["Cell", "Layer", "MapView", "Swing", "find_layers", "serve_explorer", "swing"]

# Each name is loaded from its module on first use (PEP 562, as in `kernels`): `status` reads
# the size of a map's live-detail cache (pipeline.explorer.cache) without loading Bokeh.
_HOMES = {
    "Cell": "view",
    "Layer": "view",
    "MapView": "view",
    "Swing": "pendulum",
    "find_layers": "view",
    "serve_explorer": "server",
    "swing": "pendulum",
}


def __getattr__(name: str) -> object:
    if name not in _HOMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    home = __import__(f"{__name__}.{_HOMES[name]}", fromlist=[name])
    value = getattr(home, name)
    globals()[name] = value
    return value
