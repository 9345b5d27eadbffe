"""Whole chunks as bytes: an array's metadata, and a chunk encoded with the array's own codecs.

A tile is one chunk of each array and a task writes its chunks whole, so zarr's general
`Array.setitem` (an indexer per selection, a batch per call, the encoding and the file write
each handed to a thread: about 0.6 ms a chunk whatever its size) and `open_array` (a metadata
read and parse per array, about 0.5 ms) were most of a task's time outside the kernel, with 8
chunks and 4 arrays a mirrored tile (issue 21). Here an array's metadata is parsed once per
process, keyed by its bytes (so a store re-created at the same place is never written with
stale metadata), and a chunk is encoded on the calling thread by the same codec objects, in the
same order and with the same chunk spec, as zarr's codec pipeline; the store's backend puts the
bytes (`StoreBackend.put_many`). The bytes are zarr's own: a chunk holding fill value only is
deleted rather than written, and a tile smaller than its chunk (at the grid's last row or
column) is padded with fill value, as zarr does (tests/test_chunks.py compares every file with
zarr's writes).
"""

from __future__ import annotations

import functools
import json
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from pipeline.store.backend import StoreBackend
from pipeline.store.errors import StoreError

if TYPE_CHECKING:
    from zarr.core.array_spec import ArraySpec
    from zarr.core.buffer import Buffer, NDBuffer
    from zarr.core.metadata.v3 import ArrayV3Metadata

__all__ = ["Chunk", "encode_chunk", "load_codecs", "read_metadata"]


@dataclass(frozen=True)
class Chunk:
    """One chunk to put: its key in the store and its encoded bytes (None: delete the key)."""

    key: str
    data: Buffer | None


def read_metadata(store: StoreBackend, names: Sequence[str]) -> list[ArrayV3Metadata]:
    """The metadata of the arrays at `names` (paths in the store), read at once."""
    raws = store.read_many([f"{name}/zarr.json" for name in names])
    for name, raw in zip(names, raws, strict=True):
        if raw is None:
            raise StoreError(f"{store.location} has no array {name!r}: is it a dpfractal store?")
    return [_parse_metadata(raw) for raw in raws]


@functools.lru_cache(maxsize=64)
def _parse_metadata(raw: bytes) -> ArrayV3Metadata:
    from zarr.core.metadata.v3 import ArrayV3Metadata

    return ArrayV3Metadata.from_dict(json.loads(raw))


def encode_chunk(
    metadata: ArrayV3Metadata, name: str, coords: tuple[int, ...], values: npt.NDArray
) -> Chunk:
    """The chunk at `coords` of the array `name`, holding `values` (as many dimensions as the
    chunk, each as long or shorter, from its first corner), encoded as zarr encodes it."""
    from zarr.core.array_spec import ArrayConfig
    from zarr.core.buffer import default_buffer_prototype
    from zarr.core.codec_pipeline import fill_value_or_default

    prototype = default_buffer_prototype()
    key = f"{name}/{metadata.encode_chunk_key(coords)}"
    spec = metadata.get_chunk_spec(coords, ArrayConfig.from_dict({}), prototype)
    fill = fill_value_or_default(spec)
    data = np.asarray(values, dtype=spec.dtype.to_native_dtype())
    if data.ndim != len(spec.shape):
        raise ValueError(f"{name}: values of shape {data.shape} for chunks of {spec.shape}")
    if data.shape != spec.shape:  # a tile at the grid's edge: the rest of its chunk is fill
        padded = np.full(spec.shape, fill, dtype=data.dtype)
        padded[tuple(slice(0, n) for n in data.shape)] = data
        data = padded
    chunk = prototype.nd_buffer.from_ndarray_like(data)
    if not spec.config.write_empty_chunks and _all_fill(chunk, data, fill):
        return Chunk(key, None)
    for codec in metadata.codecs:
        chunk = _encode(codec, chunk, spec)
        if chunk is None:  # a codec may drop a chunk; zarr then deletes its key
            return Chunk(key, None)
        spec = codec.resolve_metadata(spec)
    return Chunk(key, chunk)


def load_codecs() -> None:
    """Import zarr and the stores' codecs and encode one small chunk with them: what a process's
    first tile write pays otherwise (84 ms in a fresh dask worker, a first task's write 30 times
    the next one's), so that a worker pays it as it starts (pipeline/compute/tasks.py)."""
    import zarr
    from zarr.storage import MemoryStore

    from pipeline.store.layout import chunk_codecs

    array = zarr.create_array(
        MemoryStore(), shape=(2, 2), chunks=(2, 2), dtype="float32", compressors=chunk_codecs()
    )
    encode_chunk(array.metadata, "codecs", (0, 0), np.ones((2, 2), np.float32))


def _all_fill(chunk: NDBuffer, data: npt.NDArray, fill: Any) -> bool:
    # zarr's test, NDBuffer.all_equal, compares with NaN equal to NaN: against a NaN fill that
    # is "every value is NaN", which one pass says in a tenth of the time (on a tile's 3.3 MB
    # of saved states, 0.05 ms rather than 0.5).
    if data.dtype.kind == "f" and np.isnan(fill):
        return bool(np.isnan(data).all())
    return chunk.all_equal(fill)


def _encode(codec: Any, chunk: Any, spec: ArraySpec) -> Any:
    from zarr.core.sync import sync

    # zarr's sharding and numcodecs' wrappers encode only through their batch call (on zarr's
    # event loop); the rest encode here, on the calling thread.
    if _encodes_in_place(type(codec)):
        return codec._encode_sync(chunk, spec)
    (encoded,) = sync(codec.encode([(chunk, spec)]))
    return encoded


@functools.cache
def _encodes_in_place(kind: type) -> bool:
    # A runtime protocol check walks the protocol's attributes every time: once per codec class.
    from zarr.abc.codec import SupportsSyncCodec

    return issubclass(kind, SupportsSyncCodec)
