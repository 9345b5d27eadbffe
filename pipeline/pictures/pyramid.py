"""A multiscale pyramid inside the store: coarser levels that renders of large windows read.

Level 0 is the root's own arrays; level k (a group named "k") holds `flip_time` and `status`
on a grid of ceil(n / 2**k) cells over the same extent. Each level cell takes the plurality
class of the level-0 cells under it (not computed, no flip, flipped; ties in that order) and,
when flipped, the geometric mean flip time of its flipping cells: the same rule as a render, so
a render made from a level looks like one made from level 0. Levels are computed from level 0
directly, not from each other, so no level compounds another's rounding.

The levels are described twice in the root's attributes: `multiscales` (dpfractal's own, which
`open_levels` reads) and `ome` (OME-Zarr 0.5: axes, one scale and one translation per level
mapping array indices onto the stored cell centres, an `omero` display window), so napari and
other OME-Zarr readers open the map (tests/test_pyramid.py reads it with ome-zarr-py).
"""

from __future__ import annotations

import logging
import math
import warnings
from collections.abc import Callable

import numpy as np
import xarray as xr
import zarr

from pipeline.pictures.colours import FLIPPED, NO_FLIP, PENDING
from pipeline.pictures.geometry import Frame
from pipeline.pictures.maps import MapInfo, open_map, read_map_info
from pipeline.pictures.raster import aggregate_map
from pipeline.store import StoreBackend, StoreLocation, last_advanced, lock_store, open_store
from pipeline.store.layout import chunk_codecs

__all__ = ["TILE_PX", "ome_metadata", "open_levels", "plan_levels", "write_pyramid"]

log = logging.getLogger(__name__)

TILE_PX = 256
MULTISCALES_VERSION = "0.1"
OME_ZARR_VERSION = "0.5"
_AXES = [
    {"name": "theta2", "type": "space", "unit": "radian"},
    {"name": "theta1", "type": "space", "unit": "radian"},
]
_METHOD = "plurality class per block; geometric mean flip time of its flipping cells"
# Level status codes: the pixel classes mapped onto the store's own codes (no island code: a
# level cell is a block, and "no flip by t_max" covers the island too).
_LEVEL_STATUS = {PENDING: 0, FLIPPED: 1, NO_FLIP: 2}


def plan_levels(shape: tuple[int, int], tile: int = TILE_PX) -> list[tuple[int, int]]:
    """Shapes (rows, columns) of levels 1, 2, ...: halved (rounding up) until one tile holds it."""
    shapes = []
    rows, cols = shape
    while max(rows, cols) > tile:
        rows, cols = math.ceil(rows / 2), math.ceil(cols / 2)
        shapes.append((rows, cols))
    return shapes


def _level_dataset(root: xr.Dataset, info: MapInfo, shape: tuple[int, int]) -> xr.Dataset:
    rows, cols = shape
    frame = Frame(info.extent, width=cols, height=rows)
    # The log scheme's colour coordinate is log10 t: its mean is the log of the geometric mean.
    scale = info.colour_scale("log")
    classes, u = aggregate_map(root["flip_time"], frame, scale)
    flip_time = np.where(classes == FLIPPED, np.power(10.0, u), np.inf).astype(np.float32)
    flip_time[classes == PENDING] = np.nan
    status = np.zeros(classes.shape, dtype=np.uint8)
    for pixel_class, code in _LEVEL_STATUS.items():
        status[classes == pixel_class] = code
    theta1, theta2 = frame.pixel_centres()
    dims = ("theta2", "theta1")
    return xr.Dataset(
        {
            "flip_time": (dims, flip_time, {"units": "s", "long_name": "first flip time"}),
            "status": (dims, status, {"long_name": "0 pending, 1 flipped, 2 no flip by t_max"}),
        },
        coords={
            "theta1": ("theta1", theta1, {"units": "rad"}),
            "theta2": ("theta2", theta2, {"units": "rad"}),
        },
    )


def write_pyramid(
    location: StoreLocation, tile: int = TILE_PX, progress: Callable[[int], None] | None = None
) -> int:
    """Write levels 1, 2, ... into the store and the multiscales metadata; returns the count.

    Holds the store's lock (it rewrites the root attributes), and checksums every chunk as the
    map's own arrays are.

    Levels halve until one `tile` (cells) holds the whole level.
    """
    store = open_store(location)
    with lock_store(store):
        return _write_levels(store, tile, progress)


def _write_levels(store: StoreBackend, tile: int, progress: Callable[[int], None] | None) -> int:
    root = open_map(store)
    # When the map last changed: a render ignores a pyramid older than its map.
    advanced = last_advanced(store)
    info = read_map_info(root)
    shapes = plan_levels(info.shape, tile)
    datasets = [{"path": ".", "level": 0, "shape": list(info.shape)}]
    levels = [root]
    for level, shape in enumerate(shapes, start=1):
        level_ds = _level_dataset(root, info, shape)
        chunks = {"theta2": min(TILE_PX, shape[0]), "theta1": min(TILE_PX, shape[1])}
        encoding = {name: {"compressors": chunk_codecs()} for name in level_ds.variables}
        level_ds.chunk(chunks).to_zarr(
            store.zarr_root(),
            group=str(level),
            mode="w",
            zarr_format=3,
            consolidated=False,
            encoding=encoding,
        )
        datasets.append({"path": str(level), "level": level, "shape": list(shape)})
        levels.append(level_ds)
        log.info("pyramid level %d: %d x %d cells", level, shape[1], shape[0])
        if progress is not None:
            progress(level)
    group = zarr.open_group(store.zarr_root(), mode="r+")
    group.attrs["multiscales"] = [
        {
            "version": MULTISCALES_VERSION,
            "name": "flip_time",
            "type": "reduce",
            "method": _METHOD,
            "axes": _AXES,
            "datasets": datasets,
            "map_last_advanced": None if advanced is None else advanced.isoformat(),
        }
    ]
    group.attrs["ome"] = ome_metadata(levels, info)
    with warnings.catch_warnings():
        # zarr warns that consolidated metadata is not yet in the v3 spec; the store is
        # consolidated (store/layout.py does so), so it must be again to show the new groups.
        warnings.filterwarnings("ignore", message="Consolidated metadata", category=UserWarning)
        zarr.consolidate_metadata(store.zarr_root())
    return len(shapes)


def _index_transform(centres: np.ndarray, extent: tuple[float, float]) -> tuple[float, float]:
    """(scale, translation) taking an array index to its cell centre, rad: c = t + s * i."""
    if len(centres) == 1:
        return extent[1] - extent[0], float(centres[0])
    return (float(centres[-1]) - float(centres[0])) / (len(centres) - 1), float(centres[0])


def ome_metadata(levels: list[xr.Dataset], info: MapInfo) -> dict[str, object]:
    """The OME-Zarr 0.5 `ome` attributes of a root whose levels are `levels` (root first).

    Level k's array is `k/flip_time` (level 0: `flip_time`); its pixel (row, column) maps onto
    (θ2, θ1) = translation + scale * index, the cell centres stored beside it. The display
    window is the one `render` draws with: one sqrt(l/g) (or t_max / 10) to t_max, in s.
    """
    datasets = []
    for level, dataset in enumerate(levels):
        scale, translation = zip(
            _index_transform(dataset["theta2"].values, info.extent.theta2),
            _index_transform(dataset["theta1"].values, info.extent.theta1),
            strict=True,
        )
        datasets.append(
            {
                "path": "flip_time" if level == 0 else f"{level}/flip_time",
                "coordinateTransformations": [
                    {"type": "scale", "scale": list(scale)},
                    {"type": "translation", "translation": list(translation)},
                ],
            }
        )
    low, high = info.colour_scale("log").span
    return {
        "version": OME_ZARR_VERSION,
        "multiscales": [
            {
                "name": "flip_time",
                "axes": _AXES,
                "datasets": datasets,
                "type": "reduce",
                "metadata": {"method": _METHOD, "units": "s"},
            }
        ],
        "omero": {
            "name": "flip_time",
            "channels": [
                {
                    # NaN (not computed) and inf (no flip by t_max) lie outside the window.
                    "label": "flip time (s)",
                    "color": "FFFFFF",
                    "active": True,
                    "coefficient": 1.0,
                    "family": "linear",
                    "inverted": False,
                    "window": {"min": 0.0, "max": high, "start": low, "end": high},
                }
            ],
            "rdefs": {"model": "greyscale", "defaultT": 0, "defaultZ": 0},
        },
    }


def open_levels(location: StoreLocation) -> list[xr.Dataset]:
    """The store's pyramid, level 0 (the root) first.

    Only the root when no pyramid was written, or when the map gained tiles since (a warning).
    """
    store = open_store(location)
    root = open_map(store)
    (multiscales,) = root.attrs.get("multiscales") or [{}]
    if not multiscales:
        return [root]
    advanced = last_advanced(store)
    if advanced is not None and multiscales.get("map_last_advanced") != advanced.isoformat():
        log.warning(
            "%s: the pyramid predates the map's last tiles; rerun `dpfractal pyramid`",
            store.location,
        )
        return [root]
    levels = [root]
    for entry in multiscales.get("datasets", [])[1:]:
        levels.append(
            xr.open_zarr(store.zarr_root(read_only=True), group=entry["path"], consolidated=None)
        )
    return levels
