"""One page's live detail: the provisional picture of its view and the tiles painted over it.

The page draws the stored map first (upsampled where the view is finer than its cells: the
provisional picture), asks the server's `LiveTiles` for the view's quadtree tiles, and paints
each tile onto that picture as it lands (the view's `Canvas`), without touching the store.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

import kernels
from pipeline.explorer.detail import (
    Canvas,
    Detail,
    LiveCell,
    find_live_cell,
    paint_detail,
    plan_detail,
)
from pipeline.explorer.live import LiveTiles
from pipeline.explorer.view import Cell
from pipeline.pictures import ColourScale, MapInfo, Window

__all__ = ["REPAINT_S", "DetailOverlay", "Throttle"]

# Tiles landing faster than this are painted together: each repaint ships the whole picture to
# the browser, and a burst of cheap tiles (the island) would keep Bokeh's event loop busy and
# delay the next zoom's picture (scripts/bench_explorer.py --live --at 0.3,0.3).
REPAINT_S = 0.1


class Throttle:
    """Calls `notify` at most once per REPAINT_S, the last call of a burst never dropped."""

    def __init__(self, notify: Callable[[], None]) -> None:
        self.notify = notify
        self._last = 0.0
        self._timer: threading.Timer | None = None
        self._lock = threading.Lock()

    def __call__(self) -> None:
        with self._lock:
            if self._timer is not None:  # a call is already due
                return
            wait = self._last + REPAINT_S - time.monotonic()
            if wait > 0:
                self._timer = threading.Timer(wait, self._fire)
                self._timer.daemon = True
                self._timer.start()
                return
            self._last = time.monotonic()
        self.notify()

    def _fire(self) -> None:
        with self._lock:
            self._timer = None
            self._last = time.monotonic()
        self.notify()


class DetailOverlay:
    """The live part of one page over one map; `notify` is called (from any thread) on news."""

    def __init__(self, live: LiveTiles, info: MapInfo, page: str) -> None:
        self.live = live
        self.info = info
        self.page = page
        self.detail = Detail(())
        self.window: Window | None = None
        self._canvas: Canvas | None = None
        self._scale: ColourScale | None = None
        self._since = time.perf_counter()
        self._first: float | None = None  # seconds to the first pass's last tile
        self._lock = threading.Lock()
        self._notify: Throttle | None = None

    def start(
        self,
        window: Window,
        base: npt.NDArray[np.uint8],
        scale: ColourScale,
        notify: Callable[[], None],
    ) -> npt.NDArray[np.uint8]:
        """A new view: plan its detail, ask for it, and paint what is already at hand.

        `notify` (called from another thread, at most once per REPAINT_S) asks for `paint`."""
        height, width = base.shape[:2]
        detail = plan_detail(window, width, height, self.info.extent, self.info.shape)
        with self._lock:
            self.window, self.detail, self._scale = window, detail, scale
            self._canvas = Canvas(base)
            self._since, self._first = time.perf_counter(), None
        if self._notify is None or self._notify.notify != notify:
            self._notify = Throttle(notify)
        self.live.want(self.page, detail.tiles, self._notify)
        return self.paint()[0]

    def paint(self) -> tuple[npt.NDArray[np.uint8], str]:
        """The view's picture with every arrived tile, and a line saying how far it has got."""
        with self._lock:
            window, detail, canvas, scale = self.window, self.detail, self._canvas, self._scale
            if canvas is None or window is None or scale is None:
                raise ValueError("no view yet")
            if not detail.passes:
                return canvas.rgba.copy(), ""
            arrived, wanted = paint_detail(canvas, window, detail, self.live, scale)
            rgba = canvas.rgba.copy()  # the page's image; the canvas goes on being painted
            coarse = detail.passes[0]
            done = len(canvas.painted.intersection(coarse))
            elapsed = time.perf_counter() - self._since
            if self._first is None and done == len(coarse):
                self._first = elapsed
            first = self._first
        levels = "/".join(str(level) for level in detail.levels)
        two = len(detail.passes) > 1
        if arrived < wanted:
            part = f"first pass {done}/{len(coarse)}, " if two else ""
            text = (
                f"; provisional: live detail {arrived}/{wanted} tiles ({part}quadtree level "
                f"{levels}, {self.live.pending()} computing)"
            )
        else:
            part = f"; first pass in {first:.2f} s" if two and first is not None else ""
            text = (
                f"; live detail complete: {wanted} tiles (quadtree level {levels}{part}) "
                f"in {elapsed:.2f} s"
            )
        across = min(window.theta1[1] - window.theta1[0], window.theta2[1] - window.theta2[0])
        epsilon = self.info.job.certainty.epsilon
        if across < epsilon:
            text += (
                f"; the view is narrower than the certainty layer's start shift ε = {epsilon:g} "
                "rad: what it shows here is the integration, not the physics"
            )
        return rgba, text

    def cell(self, theta1: float, theta2: float) -> Cell | None:
        """The finest computed live cell under (θ1, θ2) (rad) in this view, as a map's cell."""
        with self._lock:
            detail = self.detail
        found: LiveCell | None = find_live_cell(theta1, theta2, detail, self.live)
        if found is None:
            return None
        island = kernels.never_flips(
            np.array([found.theta1]), np.array([found.theta2]), **self.info.job.island_kwargs()
        )
        status = 3 if bool(island[0]) else 1 if np.isfinite(found.flip_time) else 2
        return Cell(
            row=found.row,
            col=found.col,
            theta1=found.theta1,
            theta2=found.theta2,
            flip_time=found.flip_time,
            status=status,
            layers={"quadtree level": float(found.level)},
        )

    def close(self) -> None:
        self.live.forget(self.page)
