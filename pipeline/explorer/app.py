"""The explorer's page, one Bokeh document per browser tab.

The map is one RGBA image the size of the plot's frame: on every pan or zoom the server draws
the visible window afresh (MapView.picture) and replaces it. Range events are debounced
(DEBOUNCE_MS) and coalesce: a burst of them draws the newest window once. With live detail
(`DetailOverlay`), that picture is provisional where the view is finer than the map, and tiles
computed on the cluster are painted over it as they land. The page's URL carries its window,
layer and scale (`?theta1=a,b&theta2=c,d&layer=...&scale=...`), kept current by the browser.
Hovering reads the cell under the pointer from the store; a click opens the pendulum panel.
Over a sweep, a slider per swept parameter picks the map shown (SweepSliders), in the same
window and on the colour scale the sweep's maps share; the stored maps alone, no live detail.
"""

from __future__ import annotations

import base64
import logging
import tempfile
import time
from pathlib import Path

import numpy as np
from bokeh.document import Document
from bokeh.events import MouseMove, Tap
from bokeh.layouts import column, row
from bokeh.models import Button, CheckboxGroup, ColumnDataSource, CustomJS, Div, Range1d, Select
from bokeh.plotting import figure

from pipeline.explorer.link import URL_SYNC, read_link
from pipeline.explorer.live import LiveTiles
from pipeline.explorer.overlay import DetailOverlay
from pipeline.explorer.panel import PendulumPanel
from pipeline.explorer.sweep_sliders import SweepSliders
from pipeline.explorer.view import Cell, MapView
from pipeline.pictures import SCHEMES, ColourScale, Window, write_legend
from pipeline.store import StoreLocation

__all__ = ["DEBOUNCE_MS", "MAP_PX", "Explorer"]

log = logging.getLogger(__name__)

MAP_PX = 600  # the longer side of the map's frame
DEBOUNCE_MS = 100  # a range change waits this long for the next before the map is drawn


def _shown_location(location: StoreLocation, saved: Path | str) -> str:
    """The store as the page names it: a URL as it is, a folder relative to the current one
    when it lies below it, so a screenshot shows `out/seed.zarr`, not where this machine keeps
    it (tests/test_docs.py::test_the_explorer_lesson_serves_a_page_that_names_the_store_as_given);
    for a backend object, the location its job was saved with.
    """
    if isinstance(location, Path):
        try:
            return str(location.relative_to(Path.cwd()))
        except ValueError:
            return str(location)
    return location if isinstance(location, str) else str(saved)


class Explorer:
    """The widgets and callbacks of one session over one store."""

    def __init__(
        self,
        doc: Document,
        location: StoreLocation,
        refresh_s: float,
        size: int = MAP_PX,
        live: LiveTiles | None = None,
        start: Window | None = None,
        index: tuple[int, ...] = (),
    ) -> None:
        self.doc = doc
        self.view = MapView(location, index)
        sweep = self.view.sweep
        self.sliders = None if sweep is None else SweepSliders(doc, self.view, self._pick_map)
        if sweep is not None and live is not None:  # its tiles would be one map's
            log.warning("live detail is off over a sweep: the stored maps alone")
            live = None
        info = self.view.info
        extent = info.extent
        link = read_link(doc)
        start = link.window or start or extent
        # With live detail the plot may go anywhere on the (θ1, θ2) plane, not only the map.
        bounds = (
            (extent.theta1, extent.theta2)
            if live is None
            else ((min(-np.pi, extent.theta1[0]), max(np.pi, extent.theta1[1])),) * 2
        )
        aspect = (extent.theta2[1] - extent.theta2[0]) / (extent.theta1[1] - extent.theta1[0])
        self.width, self.height = (
            (size, max(1, round(size * aspect)))
            if aspect <= 1
            else (max(1, round(size / aspect)), size)
        )
        self.plot = figure(
            name="map",
            frame_width=self.width,
            frame_height=self.height,
            x_range=Range1d(*start.theta1, bounds=bounds[0]),
            y_range=Range1d(*start.theta2, bounds=bounds[1]),
            tools="pan,wheel_zoom,box_zoom,reset",
            active_scroll="wheel_zoom",
            toolbar_location="right",
            x_axis_label="θ1 (rad)",
            y_axis_label="θ2 (rad)",
            background_fill_color="#808080",
            border_fill_color="white",
            outline_line_color=None,
        )
        self.plot.grid.visible = False
        self.source = ColumnDataSource({"image": [], "x": [], "y": [], "dw": [], "dh": []})
        self.plot.image_rgba("image", x="x", y="y", dw="dw", dh="dh", source=self.source)
        # Subscribed before the plot joins the document, or the page never sends these.
        self.plot.on_event(MouseMove, self._hover)
        self.plot.on_event(Tap, self._click)
        self.layer = Select(
            title="layer", value="flip_time", options=[x.name for x in self.view.layers]
        )
        if link.layer in self.layer.options:
            self.layer.value = link.layer
        self.scheme = Select(
            title="colour scale",
            value=link.scale if link.scale in SCHEMES else "log",
            options=list(SCHEMES),
        )
        self.island = CheckboxGroup(labels=["island boundary"], active=[])
        self.key = Div(name="key")
        self.readout = Div(name="readout", text="hover over the map", width=320)
        self.state = Div(name="state", width=320)
        zooms = [Button(label="whole map", name="zoom-whole", width=150)]
        zooms[0].on_click(lambda: self.show(extent))
        for name, window in info.zooms.items():
            button = Button(label=name, name=f"zoom-{name}", width=150)
            button.on_click(lambda window=window: self.show(window))
            zooms.append(button)
        self.panel = PendulumPanel(doc, info)
        shown = _shown_location(location, info.job.store)
        family = "" if sweep is None else f", {sweep.summary}"
        title = Div(
            text=f"<b>{shown}</b>: {info.shape[1]} × {info.shape[0]} cells{family}, "
            f"t_max = {info.t_max:g} s, {info.pendulum} pendulum's flip",
            height=24,  # whole pixels above the map, so screen pixels are the picture's own
        )
        slid = [] if self.sliders is None else self.sliders.widgets
        controls = column(
            *slid, self.layer, self.scheme, self.island, *zooms, self.readout, self.state
        )
        doc.add_root(column(title, row(self.plot, controls), self.key, self.panel.layout))
        doc.title = "dpfractal explorer"
        x, y = self.plot.x_range, self.plot.y_range
        sync = CustomJS(
            args={"x": x, "y": y, "layer": self.layer, "scale": self.scheme}, code=URL_SYNC
        )
        for rng in (x, y):
            for attr in ("start", "end"):
                rng.on_change(attr, self._ranges_moved)
                rng.js_on_change(attr, sync)
        self.layer.js_on_change("value", sync)
        self.scheme.js_on_change("value", sync)
        self.overlay = (
            None
            if live is None
            else DetailOverlay(
                live, info, doc.session_context.id if doc.session_context else str(id(doc))
            )
        )
        self._painting = False
        if self.overlay is not None:
            overlay = self.overlay
            doc.on_session_destroyed(lambda _context: overlay.close())
        self.layer.on_change("value", self._restyle)
        self.scheme.on_change("value", self._restyle)
        self.island.on_change("active", self._restyle)
        self._drawing = False
        self._draws = 0
        self._base_text = ""
        self._pointer: tuple[float, float] | None = None  # the last hover (rad)
        self._draw_key()
        self._draw()
        doc.add_periodic_callback(self._refresh, max(100, round(refresh_s * 1000)))

    def window(self) -> Window:
        """The window the plot shows now (rad)."""
        x, y = self.plot.x_range, self.plot.y_range
        return Window((x.start, x.end), (y.start, y.end))

    def show(self, window: Window) -> None:
        """Move the plot to a window; the picture follows through the range callbacks."""
        self.plot.x_range.update(start=window.theta1[0], end=window.theta1[1])
        self.plot.y_range.update(start=window.theta2[0], end=window.theta2[1])

    def _ranges_moved(self, _attr: str, _old: float, _new: float) -> None:
        if not self._drawing:  # one draw per burst of range changes, of the newest window
            self._drawing = True
            self.doc.add_timeout_callback(self._draw, DEBOUNCE_MS)

    def _restyle(self, _attr: str, _old: object, _new: object) -> None:
        self._draw_key()
        self._draw()

    def _scale(self) -> ColourScale:
        return self.view.colour_scale(self.scheme.value)  # type: ignore[arg-type]

    def _pick_map(self, index: tuple[int, ...]) -> None:
        """Show the sweep's map at `index` in the same window; hover and panel follow it."""
        self.view.select(index)  # the key stays: the scale and the layers' spans are shared
        self._draw()
        if self._pointer is not None:
            self._describe(*self._pointer)
        self.panel.use(self.view.info, self._cell)

    def _draw(self) -> None:
        self._drawing = False
        start = time.perf_counter()
        window = self.window()
        try:
            rgba, level = self.view.picture(
                window,
                self.width,
                self.height,
                self._scale(),
                layer=self.layer.value,
                island=bool(self.island.active),
            )
        except ValueError as exc:  # a window the ranges passed through, such as an empty one
            log.debug("no picture of %s: %s", window, exc)
            return
        live = ""
        if self.overlay is not None and self.layer.value == "flip_time":
            rgba = self.overlay.start(window, rgba, self._scale(), self._tile_landed)
            live = self.overlay.paint()[1]
        self._show(rgba, window)
        (a, b), (c, d) = window.theta1, window.theta2
        pending = self.view.pending_fraction()
        self._draws += 1
        shown = "" if self.view.sweep is None else f"{self.view.sweep.label(self.view.index)}: "
        self._base_text = (
            f"{shown}view {b - a:.4g} × {d - c:.4g} rad from level {level} "
            f"in {time.perf_counter() - start:.2f} s (picture {self._draws})"
            + (f"; {pending:.0%} of the map not computed yet" if pending > 0 else "")
        )
        self.state.text = self._base_text + live

    def _show(self, rgba: np.ndarray, window: Window) -> None:
        image = np.ascontiguousarray(rgba).view(np.uint32).reshape(rgba.shape[:2])
        (a, b), (c, d) = window.theta1, window.theta2
        self.source.data = {"image": [image], "x": [a], "y": [c], "dw": [b - a], "dh": [d - c]}

    def _tile_landed(self) -> None:
        # Called on the landing thread: only schedule (the one thread-safe Document method).
        if not self._painting:
            self._painting = True
            self.doc.add_next_tick_callback(self._repaint)

    def _repaint(self) -> None:
        self._painting = False
        if self.overlay is None or self.overlay.window is None or self._drawing:
            return
        rgba, live = self.overlay.paint()
        self._show(rgba, self.overlay.window)
        self.state.text = self._base_text + live

    def _draw_key(self) -> None:
        layer = self.view.layer(self.layer.value)
        if layer.name != "flip_time":
            lo, hi = layer.span or (0.0, 1.0)
            self.key.text = (
                f"{layer.name}: {lo:.4g} (dark) to {hi:.4g} (light) {layer.units}; "
                "grey not computed, black infinite"
            )
            return
        with tempfile.TemporaryDirectory() as folder:
            path = write_legend(self._scale(), self.view.info.t_max, Path(folder) / "key.png")
            encoded = base64.b64encode(path.read_bytes()).decode()
        self.key.text = f'<img src="data:image/png;base64,{encoded}" alt="colour key">'

    def _cell(self, theta1: float, theta2: float) -> Cell | None:
        live = None if self.overlay is None else self.overlay.cell(theta1, theta2)
        return live or self.view.cell(theta1, theta2)

    def _hover(self, event: MouseMove) -> None:
        self._pointer = (event.x, event.y)
        self._describe(event.x, event.y)

    def _describe(self, theta1: float, theta2: float) -> None:
        cell = self._cell(theta1, theta2)
        self.readout.text = "off the map" if cell is None else cell.describe(self.view.info)

    def _click(self, event: Tap) -> None:
        cell = self._cell(event.x, event.y)
        if cell is not None:
            self.panel.open(cell)

    def _refresh(self) -> None:
        if self.view.changed():
            self.view.reload()
            self._draw()
