"""The explorer's sliders over a sweep: one per swept parameter, along its stored values.

A slider's position is the map's index along its dimension, and it shows the value itself
(`mass2: 2`). Moving one swaps the map and keeps the window. The page's URL carries each
slider's value (`?mass2=2&length2=0.5`, kept current by the browser as URL_SYNC keeps the
window), so a link opens that map again; a link's value that names no map of the sweep is
ignored (logged), as a malformed window is.
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable

from bokeh.document import Document
from bokeh.models import CustomJS, CustomJSTickFormatter, Div, Slider
from bokeh.models.layouts import UIElement

from pipeline.explorer.sweep import Sweep
from pipeline.explorer.view import MapView

__all__ = ["SLIDER_SYNC", "SweepSliders", "linked_index"]

log = logging.getLogger(__name__)

SLIDER_SYNC = """
const url = new URL(window.location.href);
url.searchParams.set(dim, String(values[Math.round(slider.value)]));
window.history.replaceState(null, "", url.toString());
"""
# Six significant digits, as `dpfractal status` labels a map (0.793700525984 reads 0.793701).
VALUE_FORMAT = "return Number(values[Math.round(tick)].toPrecision(6)).toString();"
SLIDER_PX = 300


def _query(doc: Document) -> dict[str, str]:
    context = doc.session_context
    request = getattr(context, "request", None) if context is not None else None
    if request is None:
        return {}
    return {
        name: values[-1].decode() if isinstance(values[-1], bytes) else str(values[-1])
        for name, values in request.arguments.items()
        if values
    }


def linked_index(doc: Document, sweep: Sweep, index: tuple[int, ...]) -> tuple[int, ...]:
    """`index` with each dimension the page's link names (`?mass2=2`) moved to that map."""
    query = _query(doc)
    picked = list(index)
    for k, axis in enumerate(sweep.axes):
        if axis.dim in query:
            try:
                picked[k] = axis.index(query[axis.dim])
            except ValueError as exc:
                log.warning("ignoring the link's %s: %s", axis.dim, exc)
    return tuple(picked)


class SweepSliders:
    """A slider per dimension of the view's sweep (a line of text for one of a single value),
    set to the map the page's link names, else to the view's; `moved(index)` hears the map
    they select whenever one moves."""

    def __init__(
        self, doc: Document, view: MapView, moved: Callable[[tuple[int, ...]], None]
    ) -> None:
        sweep = view.sweep
        assert sweep is not None
        index = linked_index(doc, sweep, view.index)
        view.select(index)
        self.index = index
        self._moved = moved
        self.widgets: list[UIElement] = []
        self.sliders: dict[str, Slider] = {}
        for k, axis in enumerate(sweep.axes):
            if len(axis.values) == 1:  # a slider needs two ends
                self.widgets.append(Div(name=f"sweep-{axis.dim}", text=axis.label(0)))
                continue
            values = list(axis.values)
            slider = Slider(
                name=f"sweep-{axis.dim}",
                title=axis.dim,
                start=0,
                end=len(values) - 1,
                step=1,
                value=index[k],
                format=CustomJSTickFormatter(args={"values": values}, code=VALUE_FORMAT),
                width=SLIDER_PX,
            )
            slider.on_change("value", functools.partial(self._slid, k))
            sync = CustomJS(
                args={"slider": slider, "dim": axis.dim, "values": values}, code=SLIDER_SYNC
            )
            slider.js_on_change("value", sync)
            self.sliders[axis.dim] = slider
            self.widgets.append(slider)

    def _slid(self, k: int, _attr: str, _old: float, new: float) -> None:
        position = round(new)
        if position == self.index[k]:
            return
        self.index = (*self.index[:k], position, *self.index[k + 1 :])
        self._moved(self.index)
