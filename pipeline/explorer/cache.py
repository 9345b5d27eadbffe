"""The live-detail cache: quadtree tiles the explorer computed, in a zarr store beside the map.

`out/seed.zarr` keeps its live tiles in `out/seed.live.zarr`: one group per quadtree level
(`L20/`), holding `flip_time` (float32, one chunk per tile) and `check` (one int64 per tile:
the CRC-32 of the tile's bytes, written after the data, so it is also the tile's done marker).
A tile reads as missing unless its check is there and matches, so a server killed mid-write
leaves at worst a tile to compute again. Reading a tile touches its check chunk's time, which
`evict` uses to drop the least recently used tiles once the cache is over its limit. The cache
belongs to the map's result hash: a store recomputed with other physics starts a fresh one.
"""

from __future__ import annotations

import logging
import os
import shutil
import threading
import zlib
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from pipeline.explorer.quadtree import QUAD_CELLS, QuadTile
from pipeline.store import StoreLocation

if TYPE_CHECKING:
    import zarr

__all__ = ["CACHE_LIMIT", "LiveCache", "live_cache_path", "cache_size"]

log = logging.getLogger(__name__)

CACHE_LIMIT = 2**30  # bytes: 1 GiB, about 16,000 tiles (the compressed tiles are smaller)
_SUFFIX = ".live.zarr"


def live_cache_path(location: StoreLocation) -> Path | None:
    """Where a map's live cache lives: beside a local store; None for a store at a URL."""
    if not isinstance(location, Path):
        return None
    name = location.name.removesuffix(".zarr")
    return location.with_name(name + _SUFFIX)


def cache_size(location: StoreLocation) -> int | None:
    """Bytes the map's live cache takes on disk; None when it has none."""
    path = live_cache_path(location)
    if path is None or not path.is_dir():
        return None
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())


def _checksum(values: npt.NDArray[np.float32]) -> int:
    return zlib.crc32(np.ascontiguousarray(values, dtype=np.float32).tobytes())


class LiveCache:
    """Tiles of flip times (s, float32) by quadtree tile, for one map's result hash."""

    def __init__(self, path: Path, result_hash: str, limit: int = CACHE_LIMIT) -> None:
        self.path = path
        self.limit = limit
        self._lock = threading.Lock()
        self._writes = 0
        self._levels: dict[int, tuple[zarr.Array, zarr.Array]] = {}
        import zarr  # here, so that `cache_size` (for `status`) does not load it

        group = zarr.open_group(str(path), mode="a")
        if group.attrs.get("result_hash") != result_hash:
            if path.exists():
                log.info("live cache %s is of another job: starting afresh", path)
                shutil.rmtree(path)
            group = zarr.open_group(str(path), mode="a")
            group.attrs["result_hash"] = result_hash
        self.group = group
        # The tiles with a done marker, listed once: `holds` is asked on the event loop, where
        # no file is read. A marker may still fail its checksum; `read` says so.
        self._present = {
            QuadTile(int(mark.parents[3].name[1:]), int(mark.parent.name), int(mark.name))
            for mark in path.glob("L*/check/c/*/*")
        }

    def holds(self, tile: QuadTile) -> bool:
        """Whether the tile has its done marker here (no I/O)."""
        return tile in self._present

    def _arrays(self, level: int, create: bool) -> tuple[zarr.Array, zarr.Array] | None:
        opened = self._levels.get(level)
        if opened is not None:
            return opened
        name = f"L{level}"
        if name not in self.group:
            if not create:
                return None
            with self._lock:
                sub = self.group.require_group(name)
                n = 1 << level
                sub.require_array(
                    "flip_time",
                    shape=(n * QUAD_CELLS, n * QUAD_CELLS),
                    chunks=(QUAD_CELLS, QUAD_CELLS),
                    dtype="float32",
                    fill_value=np.float32(np.nan),
                )
                sub.require_array(
                    "check", shape=(n, n), chunks=(1, 1), dtype="int64", fill_value=-1
                )
        sub = self.group[name]
        opened = self._levels[level] = (sub["flip_time"], sub["check"])
        return opened

    def _check_file(self, tile: QuadTile) -> Path:
        return self.path / f"L{tile.level}" / "check" / "c" / str(tile.row) / str(tile.col)

    def read(self, tile: QuadTile) -> npt.NDArray[np.float32] | None:
        """The tile's flip times (rows along θ2), or None if not cached or damaged."""
        arrays = self._arrays(tile.level, create=False)
        if arrays is None:
            return None
        times, check = arrays
        expected = int(check[tile.row, tile.col])
        if expected < 0:
            return None
        rows = slice(tile.row * QUAD_CELLS, (tile.row + 1) * QUAD_CELLS)
        cols = slice(tile.col * QUAD_CELLS, (tile.col + 1) * QUAD_CELLS)
        values = np.asarray(times[rows, cols])
        if _checksum(values) != expected:
            log.warning("live cache tile %s fails its checksum: computing it again", tile.key)
            return None
        try:
            os.utime(self._check_file(tile))  # recently used
        except OSError:
            pass
        return values

    def write(self, tile: QuadTile, values: npt.NDArray[np.floating]) -> None:
        """Store a tile: its data first, its checksum (the done marker) last."""
        values = np.asarray(values, dtype=np.float32).reshape(QUAD_CELLS, QUAD_CELLS)
        times, check = self._arrays(tile.level, create=True)
        rows = slice(tile.row * QUAD_CELLS, (tile.row + 1) * QUAD_CELLS)
        cols = slice(tile.col * QUAD_CELLS, (tile.col + 1) * QUAD_CELLS)
        times[rows, cols] = values
        check[tile.row, tile.col] = _checksum(values)
        self._present.add(tile)
        self._writes += 1
        if self._writes % 32 == 0:
            self.evict()

    def evict(self) -> int:
        """Drop least recently used tiles until the cache is under 90 % of its limit; how many."""
        size = cache_size(self.path.with_name(self.path.name.removesuffix(_SUFFIX) + ".zarr"))
        if size is None or size <= self.limit:
            return 0
        marks = sorted(self.path.glob("L*/check/c/*/*"), key=lambda f: f.stat().st_mtime)
        dropped = 0
        for mark in marks:
            if size <= 0.9 * self.limit:
                break
            level = mark.parents[3].name
            data = self.path / level / "flip_time" / "c" / mark.parent.name / mark.name
            self._present.discard(QuadTile(int(level[1:]), int(mark.parent.name), int(mark.name)))
            for f in (mark, data):  # the marker first: a half-dropped tile reads as missing
                try:
                    size -= f.stat().st_size
                    f.unlink()
                except OSError:
                    pass
            dropped += 1
        log.info("live cache %s: dropped %d least recently used tiles", self.path, dropped)
        return dropped
