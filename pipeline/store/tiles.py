"""Tile IO: write one tile's arrays (done marker last), find the tiles done, see progress."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from datetime import datetime

import numpy as np
import numpy.typing as npt

from pipeline.metrics import DONE_ARRAY, ArraySpec
from pipeline.store.backend import StoreLocation, open_store
from pipeline.store.retries import StoreUnavailable
from pipeline.tiling import Tile

__all__ = ["clear_tiles", "done_tiles", "last_advanced", "mirror_values", "read_tile", "write_tile"]


def write_tile(
    location: StoreLocation,
    tile: Tile,
    values: Mapping[str, npt.NDArray],
    arrays: Sequence[ArraySpec],
    mirror: Tile | None = None,
    map_index: tuple[int, ...] = (),
) -> None:
    """Write one tile (and its point mirror, values flipped on both axes): data, then marker.

    `map_index` is the map's index along a sweep's leading dimensions (none without a sweep).

    `values` holds each array of `arrays` in the tile's shape. The last of `arrays` is the
    tile's commit marker (a run's done marker, an extension's `horizon`): every other array is
    written at once (their chunks are independent: IO and compression overlap, and the mirror's
    values are built on a thread while the tile's own chunks encode), and the marker only after
    all of them, in the tile and its mirror. zarr's local store writes each chunk to a temporary
    file and renames it, so a killed writer leaves a chunk either old or new; writing the marker
    last means a tile whose marker is written has every other array in place
    (tests/test_store_recovery.py, tests/test_store.py, tests/test_extension.py).
    """
    from zarr.core.sync import sync

    if not arrays:
        return
    root = open_store(location).zarr_root()
    # One trip to zarr's event loop per tile (each costs a thread hand-over and a wake-up).
    sync(_write_tile(root, arrays, tile, values, mirror, map_index))


async def _write_tile(
    root: object,
    specs: Sequence[ArraySpec],
    tile: Tile,
    values: Mapping[str, npt.NDArray],
    mirror: Tile | None,
    map_index: tuple[int, ...],
) -> None:
    # Open every array at once, the marker's too (opening writes nothing); write every chunk
    # but the marker's at once; the marker's chunks once all of those are in place.
    import asyncio

    from zarr.api.asynchronous import open_array

    opened = await asyncio.gather(
        *(open_array(store=root, path=spec.name, mode="r+") for spec in specs)
    )
    *data, marker = zip(specs, opened, strict=True)
    await asyncio.gather(
        *(_write_array(array, spec, tile, values, mirror, map_index) for spec, array in data)
    )
    await _write_array(marker[1], marker[0], tile, values, mirror, map_index)


async def _write_array(
    array: object,
    spec: ArraySpec,
    tile: Tile,
    values: Mapping[str, npt.NDArray],
    mirror: Tile | None,
    map_index: tuple[int, ...],
) -> None:
    # The tile's chunk and its mirror's, concurrently.
    import asyncio

    data = np.asarray(values[spec.name], dtype=spec.dtype)
    writes = [array.setitem((*map_index, tile.rows, tile.cols), data)]
    if mirror is not None:
        writes.append(_write_mirror(array, spec, data, mirror, map_index))
    await asyncio.gather(*writes)


async def _write_mirror(
    array: object,
    spec: ArraySpec,
    data: npt.NDArray,
    mirror: Tile,
    map_index: tuple[int, ...],
) -> None:
    import asyncio

    if any(sign != 1 for sign in spec.mirror_sign):  # work to do: on a thread, off the loop
        flipped = await asyncio.to_thread(mirror_values, data, spec)
    else:
        flipped = mirror_values(data, spec)  # a view
    await array.setitem((*map_index, mirror.rows, mirror.cols), flipped)


def mirror_values(data: npt.NDArray, spec: ArraySpec) -> npt.NDArray:
    """The mirror tile's values of one array: flipped on both axes, the fields the mirror
    negates negated, but never a NaN (not computed), whose sign bit would make its bytes differ
    from the mirror tile computed on its own."""
    flipped = data[::-1, ::-1]
    if all(sign == 1 for sign in spec.mirror_sign):
        return flipped
    # One copy, then the negated fields' non-NaN values negated in place: -x is x * -1 to the
    # bit, so these are the bytes of `flipped * sign` with NaN kept (one pass fewer, no
    # temporaries).
    out = np.array(flipped)
    negate = np.asarray(spec.mirror_sign) < 0
    np.negative(out, out=out, where=negate & ~np.isnan(out))
    return out


def done_tiles(
    location: StoreLocation, plan: Sequence[Tile], map_index: tuple[int, ...] = ()
) -> list[Tile]:
    """The tiles of `plan` whose done-marker chunk exists, from one listing of its keys.

    One tile is one chunk, written whole by one task after every other array of the tile, and
    never all zero (zarr stores no chunk that is all fill value): so a chunk that exists marks a
    finished tile. Nothing is read per tile, which keeps `status` and planning fast on a store
    of tens of thousands of tiles, on disk as on object storage; a chunk damaged after it was
    written is for `dpfractal verify` to find.
    """
    written = set()
    # A sweep's map: status/c/K[/L]/ROW/COL, the map's index first.
    lead = [str(i) for i in map_index]
    prefix = "/".join([DONE_ARRAY, "c", *lead])
    for key in open_store(location).keys(prefix):
        parts = key.split("/")  # status/c/ROW/COL
        row, col = parts[-2:]
        if len(parts) == 4 + len(lead) and parts[2:-2] == lead and row.isdigit() and col.isdigit():
            written.add((int(row), int(col)))
    return [tile for tile in plan if (tile.row, tile.col) in written]


def last_advanced(location: StoreLocation) -> datetime | None:
    """When a done-marker chunk was last written (local time), or None before the first."""
    return open_store(location).newest_write(f"{DONE_ARRAY}/c")


def read_tile(
    location: StoreLocation,
    tile: Tile,
    arrays: Sequence[ArraySpec],
    map_index: tuple[int, ...] = (),
) -> tuple[dict[str, npt.NDArray], dict[str, str]]:
    """One tile of each array, and why each array that could not be read failed.

    A checksum mismatch, a truncated chunk or an unreadable file lands in the second mapping,
    keyed by array name; a missing chunk reads as the array's fill value, as zarr defines.
    """
    import zarr

    root = open_store(location).zarr_root(read_only=True)
    values: dict[str, npt.NDArray] = {}
    errors: dict[str, str] = {}
    # The done marker first: a writer puts it last, so whatever the marker says is done has
    # its data in place by the time the other arrays are read.
    for spec in _marker_first(arrays):
        try:
            array = zarr.open_array(root, path=spec.name, mode="r")
            values[spec.name] = np.asarray(array[(*map_index, tile.rows, tile.cols)])
        except StoreUnavailable:
            raise  # the store did not answer: that is no damage
        except Exception as exc:  # noqa: BLE001 - every way a chunk fails to decode is damage
            # The first sentence: "Stored and computed checksum do not match", say.
            first = " ".join(str(exc).split()).split(". ")[0][:200]
            errors[spec.name] = f"{type(exc).__name__}: {first}"
    return values, errors


def clear_tiles(
    location: StoreLocation,
    tiles: Sequence[Tile],
    arrays: Sequence[ArraySpec],
    map_index: tuple[int, ...] = (),
) -> None:
    """Mark tiles not computed: the done marker first, then every other array's fill value.

    A whole chunk of fill value is deleted rather than written (zarr does not store empty
    chunks), and no old chunk is read, so a chunk that no longer decodes is cleared too.
    """
    import zarr

    root = open_store(location).zarr_root()
    for spec in _marker_first(arrays):
        array = zarr.open_array(root, path=spec.name, mode="r+")
        for tile in tiles:
            empty = np.full((*tile.shape, *spec.cell_shape), spec.fill_value, dtype=spec.dtype)
            array[(*map_index, tile.rows, tile.cols)] = empty


def _marker_first(arrays: Sequence[ArraySpec]) -> list[ArraySpec]:
    # The reverse of the write order's end: reads and clears go through the done marker first.
    return sorted(arrays, key=lambda spec: spec.name != DONE_ARRAY)
