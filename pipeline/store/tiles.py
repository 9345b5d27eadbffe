"""Tile IO: write one tile's arrays (done marker last), find the tiles done, see progress."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from datetime import datetime
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from pipeline.metrics import DONE_ARRAY, ArraySpec
from pipeline.store.backend import StoreLocation, open_store
from pipeline.store.chunks import Chunk, encode_chunk, read_metadata
from pipeline.store.retries import StoreUnavailable
from pipeline.tiling import Tile

if TYPE_CHECKING:
    from zarr.core.metadata.v3 import ArrayV3Metadata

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
    tile's commit marker (a run's done marker, an extension's `horizon`): every other array's
    chunks are put first, and the marker's only after all of them, in the tile and its mirror.
    Each chunk is put whole (a local file is written beside its place and renamed over it; an
    object is one PUT), so a killed writer leaves a chunk either old or new; writing the marker
    last means a tile whose marker is written has every other array in place
    (tests/test_store_recovery.py, tests/test_store.py, tests/test_extension.py). The chunks'
    bytes are zarr's, encoded here rather than through `Array.setitem` (pipeline/store/chunks.py).
    """
    if not arrays:
        return
    store = open_store(location)
    metadata = read_metadata(store, [spec.name for spec in arrays])
    chunks = [
        _tile_chunks(spec, meta, tile, values[spec.name], mirror, map_index)
        for spec, meta in zip(arrays, metadata, strict=True)
    ]
    *data, marker = chunks
    store.put_many([(chunk.key, chunk.data) for array in data for chunk in array])
    store.put_many([(chunk.key, chunk.data) for chunk in marker])


def _tile_chunks(
    spec: ArraySpec,
    metadata: ArrayV3Metadata,
    tile: Tile,
    values: npt.NDArray,
    mirror: Tile | None,
    map_index: tuple[int, ...],
) -> list[Chunk]:
    # The tile's chunk of one array and its mirror's. A cell of several fields keeps them on a
    # trailing axis: its chunk index there is 0.
    data = np.asarray(values, dtype=spec.dtype)
    fields = (0,) * len(spec.cell_shape)
    lead = (1,) * len(map_index)  # a sweep's map is one chunk along each of its dimensions
    coords = (*map_index, tile.row, tile.col, *fields)
    own = encode_chunk(metadata, spec.name, coords, data.reshape(lead + data.shape))
    if mirror is None:
        return [own]
    coords = (*map_index, mirror.row, mirror.col, *fields)
    if own.data is None and _mirror_keeps_fill(spec, metadata):
        # All fill value (a tile whose every cell flipped has no saved states): so is the
        # mirror's, which then costs no flipped copy (3.3 MB of states on a seed-10M tile).
        return [own, Chunk(f"{spec.name}/{metadata.encode_chunk_key(coords)}", None)]
    flipped = mirror_values(data, spec).reshape(lead + data.shape)
    return [own, encode_chunk(metadata, spec.name, coords, flipped)]


def _mirror_keeps_fill(spec: ArraySpec, metadata: ArrayV3Metadata) -> bool:
    # Whether the mirror of a chunk of fill value is fill value: always when no field changes
    # sign, and for a NaN fill (mirror_values keeps NaN); a negated 0.0 fill is -0.0, whose
    # bits zarr tells apart.
    fill = metadata.fill_value
    if all(sign == 1 for sign in spec.mirror_sign):
        return True
    return np.asarray(fill).dtype.kind == "f" and bool(np.isnan(fill))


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
