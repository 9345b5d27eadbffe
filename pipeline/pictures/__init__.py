"""The read side: open a stored map, place windows and frames on it, colour it, rasterise it
through datashader, build its pyramid and tile tree, and write images. Never computes a map.

This is the notebook API (scripts/explore.ipynb):

    from pipeline.pictures import open_map, read_map_info, Frame, Window, render_frame
"""

from pipeline.pictures.colours import SCHEMES, ColourScale, shade_classes, shade_times
from pipeline.pictures.evolution import evolution_frames, evolution_horizons
from pipeline.pictures.geometry import (
    Frame,
    Window,
    WindowError,
    cell_edges,
    cells_in,
    cells_window,
    fit_size,
    window_cells,
    zoom_windows,
)
from pipeline.pictures.images import captioned, write_gif, write_png
from pipeline.pictures.legend import write_legend
from pipeline.pictures.maps import (
    MapInfo,
    at_horizon,
    at_shorter_horizon,
    open_map,
    read_map_info,
)
from pipeline.pictures.pyramid import open_levels, plan_levels, write_pyramid
from pipeline.pictures.raster import Picture, aggregate_map, choose_level, preload, render_frame
from pipeline.pictures.video import write_mp4
from pipeline.pictures.xyz import max_zoom, plan_xyz_tiles, write_tiles

__all__ = [
    "SCHEMES",
    "ColourScale",
    "Frame",
    "MapInfo",
    "at_horizon",
    "at_shorter_horizon",
    "Picture",
    "Window",
    "WindowError",
    "aggregate_map",
    "captioned",
    "cell_edges",
    "cells_in",
    "cells_window",
    "choose_level",
    "evolution_frames",
    "evolution_horizons",
    "fit_size",
    "max_zoom",
    "open_levels",
    "open_map",
    "plan_levels",
    "plan_xyz_tiles",
    "preload",
    "read_map_info",
    "render_frame",
    "shade_classes",
    "shade_times",
    "window_cells",
    "write_gif",
    "write_legend",
    "write_mp4",
    "write_png",
    "write_pyramid",
    "write_tiles",
    "zoom_windows",
]
