"""Live detail: the quadtree tiles the open pages want, computed on a dask cluster, shared.

One `LiveTiles` serves every page of a server. A page says which tiles its view wants, in the
order it wants them (coarse pass first, nearest the centre first); tiles already held (in
memory or in the cache) are not computed again, a tile two pages want is computed once, and a
tile no page wants any more has its future cancelled. A task is `kernels.flip_times` itself at
the tile's cell centres with the map's own physics, flip rule, horizon and tolerances
(`Job.kernel_kwargs`), so a live tile holds the numbers a map of those cells would.

Results land on one thread of this process (never on Bokeh's event loop): into the cache, into
a bounded in-memory LRU, then each page that wants the tile hears of it through its `notify`
(which only schedules a redraw with `add_next_tick_callback`).
"""

from __future__ import annotations

import logging
import threading
import uuid
from collections import OrderedDict
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

import kernels
from pipeline.config import Job
from pipeline.explorer.cache import LiveCache
from pipeline.explorer.quadtree import QuadTile

if TYPE_CHECKING:
    from distributed import Client, Future

__all__ = ["MEMORY_TILES", "LiveTiles", "tile_times"]

log = logging.getLogger(__name__)

MEMORY_TILES = 1024  # tiles held in memory (64 KB each): 64 MB, whatever the number of zooms


def tile_times(job: Job, tile: QuadTile) -> npt.NDArray[np.float32]:
    """A tile's flip times (s; inf: no flip by t_max), rows along θ2, computed here."""
    theta1, theta2 = tile.centres()
    times = kernels.flip_times(theta1, theta2, **job.kernel_kwargs())
    return np.asarray(times, dtype=np.float32).reshape(tile.axes()[1].size, -1)


class LiveTiles:
    """The tiles of one map that pages want, held, cached and computed on `client`."""

    def __init__(self, client: Client, job: Job, cache: LiveCache | None) -> None:
        self.client = client
        self.job = job
        self.cache = cache
        self.submitted = 0  # tasks sent to the cluster, ever
        self.cancelled = 0  # of those, cancelled because no page wanted them any more
        self._kwargs = job.kernel_kwargs()
        self._held: OrderedDict[QuadTile, npt.NDArray[np.float32]] = OrderedDict()
        self._futures: dict[QuadTile, Future] = {}
        self._wants: dict[str, set[QuadTile]] = {}
        self._listeners: dict[str, Callable[[], None]] = {}
        self._lock = threading.RLock()
        self._landing = ThreadPoolExecutor(1, thread_name_prefix="live-tiles")

    def get(self, tile: QuadTile) -> npt.NDArray[np.float32] | None:
        """The tile's flip times if held here or in the cache, else None."""
        with self._lock:
            values = self._held.get(tile)
            if values is not None:
                self._held.move_to_end(tile)
                return values
            if tile in self._futures:  # being computed: not in the cache either
                return None
        values = self.cache.read(tile) if self.cache is not None else None
        if values is not None:
            self._hold(tile, values)
        return values

    def _hold(self, tile: QuadTile, values: npt.NDArray[np.float32]) -> None:
        with self._lock:
            self._held[tile] = values
            self._held.move_to_end(tile)
            while len(self._held) > MEMORY_TILES:
                self._held.popitem(last=False)

    def pending(self) -> int:
        """Tasks on the cluster for this map now."""
        with self._lock:
            return len(self._futures)

    def want(self, page: str, tiles: Sequence[QuadTile], notify: Callable[[], None]) -> int:
        """Set the tiles `page` wants, most wanted first; returns how many are still to come.

        Starts the missing ones (priority by their place in `tiles`) and cancels the futures of
        tiles that no page wants any more.
        """
        missing = [tile for tile in tiles if self.get(tile) is None]
        with self._lock:
            self._wants[page] = set(tiles)
            self._listeners[page] = notify
            for rank, tile in enumerate(missing):
                if tile not in self._futures:
                    self._submit(tile, priority=len(missing) - rank)
            self._cancel_unwanted()
        return len(missing)

    def forget(self, page: str) -> None:
        """A page closed: its tiles are no longer wanted by it."""
        with self._lock:
            self._wants.pop(page, None)
            self._listeners.pop(page, None)
            self._cancel_unwanted()

    def _cancel_unwanted(self) -> None:
        wanted = set().union(*self._wants.values())
        stale = [tile for tile in self._futures if tile not in wanted]
        if stale:
            self.client.cancel([self._futures.pop(tile) for tile in stale])
            self.cancelled += len(stale)

    def _submit(self, tile: QuadTile, priority: int) -> None:
        theta1, theta2 = tile.centres()
        # A fresh key per submission: a cancelled key submitted again at once can come back
        # cancelled; pages share a tile's work through `_futures`, not through the key.
        future = self.client.submit(
            kernels.flip_times,
            theta1,
            theta2,
            **self._kwargs,
            key=f"live-{tile.key}-{uuid.uuid4().hex[:8]}",
            priority=priority,
        )
        self._futures[tile] = future
        self.submitted += 1
        future.add_done_callback(lambda f, tile=tile: self._landing.submit(self._land, tile, f))

    def _land(self, tile: QuadTile, future: Future) -> None:
        with self._lock:
            if self._futures.get(tile) is future:
                del self._futures[tile]
        if future.status != "finished":  # cancelled, or failed (said once, then left to retry)
            if future.status == "error":
                log.warning("live tile %s failed: %s", tile.key, future.exception())
            return
        values = np.asarray(future.result(), dtype=np.float32).reshape(tile.axes()[1].size, -1)
        self._hold(tile, values)
        if self.cache is not None:
            try:
                self.cache.write(tile, values)
            except OSError as exc:
                log.warning("live cache: cannot write tile %s: %s", tile.key, exc)
        with self._lock:
            listeners = [
                self._listeners[page]
                for page, tiles in self._wants.items()
                if tile in tiles and page in self._listeners
            ]
        for notify in listeners:
            notify()

    def close(self) -> None:
        """Cancel everything in flight and stop the landing thread."""
        with self._lock:
            self._wants.clear()
            self._cancel_unwanted()
        self._landing.shutdown(wait=False, cancel_futures=True)
