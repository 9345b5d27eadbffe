"""The explorer: a Bokeh server app over a store, to pan and zoom the map at any depth, read the
cell under the pointer, and watch a clicked start's pendulum swing.

Every script and style the page loads comes from the installed Bokeh package, served by the app
itself (no CDN), so it works with no network:

    from pipeline.explorer import serve_explorer
    serve_explorer("out/seed-10M.zarr", port=5006)
"""

from pipeline.explorer.pendulum import Swing, swing
from pipeline.explorer.server import serve_explorer
from pipeline.explorer.view import Cell, Layer, MapView, find_layers

__all__ = ["Cell", "Layer", "MapView", "Swing", "find_layers", "serve_explorer", "swing"]
