"""Live detail: the quadtree tiles the open pages want, computed on a dask cluster, shared.

One `LiveTiles` serves every page of a server. A page says which tiles its view wants, in the
order it wants them (coarse pass first, nearest the centre first); tiles already held (in
memory or in the cache) are not computed again, a tile two pages want is computed once, and a
tile no page wants any more has its future cancelled. A task is `kernels.flip_times` itself at
the tile's cell centres with the map's own physics, flip rule, horizon and tolerances
(`Job.kernel_kwargs`), so a live tile holds the numbers a map of those cells would; the worker
makes the centres from the tile's indices (`QuadTile.centres`) and returns float32, so a task
travels as a few numbers and comes back as 64 KB.

Nothing here blocks the caller (Bokeh's event loop): `want` and `get` touch memory only. Tiles
land on one thread of this process: held in a bounded in-memory LRU, then each page that wants
the tile hears of it through its `notify` (which only schedules a redraw); the cache's reads
(a tile it holds) and writes (a tile just computed, after the pages heard) run on another
thread, off the path from a finished task to the screen.
"""

from __future__ import annotations

import logging
import os
import threading
import uuid
from collections import OrderedDict
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

import kernels
from pipeline.config import Job
from pipeline.explorer.cache import LiveCache
from pipeline.explorer.quadtree import QUAD_CELLS, QuadTile

if TYPE_CHECKING:
    from distributed import Client, Future

__all__ = ["MEMORY_TILES", "LiveTiles", "tile_times"]

log = logging.getLogger(__name__)

MEMORY_TILES = 1024  # tiles held in memory (64 KB each): 64 MB, whatever the number of zooms
# A warm-up task outranks every tile: a tile's priority is at most the tiles a view wants.
_WARM_PRIORITY = 2**30
# Workers this server started yield the CPU to it and to the browser beside it (the page's
# pictures before the tiles: scripts/bench_explorer.py --live); idle CPU is theirs all the same.
WORKER_NICENESS = 10


def _compute_tile(tile: QuadTile, kwargs: dict[str, Any]) -> npt.NDArray[np.float32]:
    """The task: a tile's flip times (s, float32; rows along θ2), run on a worker."""
    theta1, theta2 = tile.centres()
    times = kernels.flip_times(theta1, theta2, **kwargs)
    return np.asarray(times, dtype=np.float32).reshape(QUAD_CELLS, QUAD_CELLS)


def _prepare_worker(kwargs: dict[str, Any], server: int) -> None:
    """On a worker: load the flip kernel (from numba's cache) before its first tile needs it,
    and lower the priority of its task thread (Linux's nice is per thread; a worker runs its
    tasks on one) if the server's own process started it (a LocalCluster)."""
    if os.getppid() == server and hasattr(os, "nice"):
        os.nice(max(0, WORKER_NICENESS - os.nice(0)))
    kernels.flip_times(np.array([2.0]), np.array([2.0]), **kwargs)  # off the island


def tile_times(job: Job, tile: QuadTile) -> npt.NDArray[np.float32]:
    """A tile's flip times (s; inf: no flip by t_max), rows along θ2, computed here."""
    return _compute_tile(tile, job.kernel_kwargs())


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
        self._reading: set[QuadTile] = set()  # cached tiles being read on the cache thread
        self._wants: dict[str, set[QuadTile]] = {}
        self._ranks: dict[str, dict[QuadTile, int]] = {}
        self._listeners: dict[str, Callable[[], None]] = {}
        self._lock = threading.RLock()
        self._landing = ThreadPoolExecutor(1, thread_name_prefix="live-tiles")
        self._disk = ThreadPoolExecutor(1, thread_name_prefix="live-cache")
        self._warming: set[Future] = set()
        self._warm_workers()

    def _warm_workers(self) -> None:
        # Each worker loads the kernel now, not inside the first zoom's first tiles (0.4 s a
        # process from a warm numba cache, more on a loaded machine). Workers that join later
        # load it in their first tile. Held until done, then dropped: the scheduler forgets it
        # (fire_and_forget can leave the key in memory).
        for address in self.client.scheduler_info().get("workers", {}):
            future = self.client.submit(
                _prepare_worker,
                self._kwargs,
                os.getpid(),
                key=f"live-warm-{uuid.uuid4().hex[:8]}",
                workers=[address],
                allow_other_workers=False,
                priority=_WARM_PRIORITY,
                pure=False,
            )
            self._warming.add(future)
            future.add_done_callback(self._warmed)

    def _warmed(self, future: Future) -> None:
        with self._lock:
            self._warming.discard(future)

    def warming(self) -> int:
        """Workers still loading the kernel."""
        with self._lock:
            return len(self._warming)

    def get(self, tile: QuadTile) -> npt.NDArray[np.float32] | None:
        """The tile's flip times if held in memory, else None (no I/O: `want` fetches)."""
        with self._lock:
            values = self._held.get(tile)
            if values is not None:
                self._held.move_to_end(tile)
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

        Reads the cached ones on the cache thread, starts the others (priority by their place
        in `tiles`) and cancels the futures of tiles that no page wants any more.
        """
        with self._lock:
            missing = [tile for tile in tiles if tile not in self._held]
            self._wants[page] = set(tiles)
            self._ranks[page] = {tile: len(missing) - rank for rank, tile in enumerate(missing)}
            self._listeners[page] = notify
            for tile in missing:
                if tile in self._futures or tile in self._reading:
                    continue
                if self.cache is not None and self.cache.holds(tile):
                    self._reading.add(tile)
                    self._disk.submit(self._read, tile)
                else:
                    self._submit(tile, priority=self._ranks[page][tile])
            self._cancel_unwanted()
        return len(missing)

    def forget(self, page: str) -> None:
        """A page closed: its tiles are no longer wanted by it."""
        with self._lock:
            self._wants.pop(page, None)
            self._ranks.pop(page, None)
            self._listeners.pop(page, None)
            self._cancel_unwanted()

    def _wanted(self, tile: QuadTile) -> bool:
        return any(tile in tiles for tiles in self._wants.values())

    def _cancel_unwanted(self) -> None:
        stale = [tile for tile in self._futures if not self._wanted(tile)]
        if stale:
            self.client.cancel([self._futures.pop(tile) for tile in stale])
            self.cancelled += len(stale)

    def _submit(self, tile: QuadTile, priority: int) -> None:
        # A fresh key per submission: a cancelled key submitted again at once can come back
        # cancelled; pages share a tile's work through `_futures`, not through the key.
        future = self.client.submit(
            _compute_tile,
            tile,
            self._kwargs,
            key=f"live-{tile.key}-{uuid.uuid4().hex[:8]}",
            priority=priority,
            pure=False,
        )
        self._futures[tile] = future
        self.submitted += 1
        future.add_done_callback(lambda f, tile=tile: self._landing.submit(self._land, tile, f))

    def _read(self, tile: QuadTile) -> None:
        """On the cache thread: a cached tile into memory, or computed if it fails its check."""
        try:
            values = self.cache.read(tile) if self.cache is not None else None
        except (OSError, ValueError) as exc:  # unreadable: computed again, as a damaged one
            log.warning("live cache: cannot read tile %s: %s", tile.key, exc)
            values = None
        with self._lock:
            self._reading.discard(tile)
            if values is None:  # damaged or dropped since: compute it, if still wanted
                ranks = [r[tile] for r in self._ranks.values() if tile in r]
                if ranks and tile not in self._futures:
                    self._submit(tile, priority=max(ranks))
                return
        self._hold(tile, values)
        self._tell(tile)

    def _land(self, tile: QuadTile, future: Future) -> None:
        with self._lock:
            if self._futures.get(tile) is future:
                del self._futures[tile]
        if future.status != "finished":  # cancelled, or failed (said once, then left to retry)
            if future.status == "error":
                log.warning("live tile %s failed: %s", tile.key, future.exception())
            return
        values = future.result()
        self._hold(tile, values)
        self._tell(tile)
        if self.cache is not None:  # after the pages heard: the cache is not on their path
            self._disk.submit(self._write, tile, values)

    def _tell(self, tile: QuadTile) -> None:
        with self._lock:
            listeners = [
                self._listeners[page]
                for page, tiles in self._wants.items()
                if tile in tiles and page in self._listeners
            ]
        for notify in listeners:
            notify()

    def _write(self, tile: QuadTile, values: npt.NDArray[np.float32]) -> None:
        try:
            self.cache.write(tile, values)  # type: ignore[union-attr]
        except OSError as exc:
            log.warning("live cache: cannot write tile %s: %s", tile.key, exc)

    def close(self) -> None:
        """Cancel everything in flight and stop the landing and cache threads."""
        with self._lock:
            self._wants.clear()
            self._cancel_unwanted()
            warming, self._warming = list(self._warming), set()
        if warming:
            self.client.cancel(warming)
        self._landing.shutdown(wait=False, cancel_futures=True)
        self._disk.shutdown(wait=True, cancel_futures=True)  # a write under way ends whole
