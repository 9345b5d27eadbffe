"""The pendulum panel: a clicked start's two arms in motion beside its angle traces.

Hidden until the first click. The server steps the animation (a periodic callback at
PLAYBACK_FPS), moving the arms and a time marker on the traces; the flip is a red line on the
traces and turns the arms red from then on.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from bokeh.document import Document
from bokeh.layouts import column, row
from bokeh.models import ColumnDataSource, Div, Span
from bokeh.plotting import figure

from pipeline.explorer.pendulum import PLAYBACK_FPS, Swing, swing
from pipeline.explorer.view import Cell
from pipeline.pictures import MapInfo

__all__ = ["PendulumPanel"]

ARM_COLOUR, FLIPPED_COLOUR = "#1f3b73", "#d62728"


class PendulumPanel:
    """The panel's figures and its animation; `open(cell)` shows that cell's start."""

    def __init__(self, doc: Document, info: MapInfo) -> None:
        self.doc = doc
        self.info = info
        span = _reach(info)
        self.arms = figure(
            name="arms",
            width=320,
            height=320,
            x_range=(-span, span),
            y_range=(-span, span),
            match_aspect=True,
            tools="",
            toolbar_location=None,
            title="pendulum",
        )
        self.arm_source = ColumnDataSource({"x": [0.0, 0.0, 0.0], "y": [0.0, 0.0, 0.0]})
        self.arm_line = self.arms.line("x", "y", source=self.arm_source, line_width=4)
        self.arms.scatter("x", "y", source=self.arm_source, size=12, color="black")
        self.traces = figure(
            name="traces",
            width=520,
            height=320,
            tools="",
            toolbar_location=None,
            x_axis_label="t (s)",
            y_axis_label="angle (rad)",
        )
        self.trace_source = ColumnDataSource({"t": [], "theta1": [], "theta2": []})
        self.traces.line("t", "theta1", source=self.trace_source, legend_label="θ1")
        self.traces.line("t", "theta2", source=self.trace_source, color="orange", legend_label="θ2")
        self.flip_mark = Span(dimension="height", line_color=FLIPPED_COLOUR, line_width=2)
        self.now_mark = Span(dimension="height", line_color="grey", line_dash="dashed")
        self.flip_mark.visible = False
        self.traces.add_layout(self.flip_mark)
        self.traces.add_layout(self.now_mark)
        self.caption = Div(name="pendulum-caption", width=840)
        self.layout = column(self.caption, row(self.arms, self.traces), visible=False)
        self.swing: Swing | None = None
        self.cell: Cell | None = None
        self.frame = 0
        self._callback = None

    def use(self, info: MapInfo, find: Callable[[float, float], Cell | None]) -> None:
        """Take another map's physics (a sweep's); an open panel plays its start there anew,
        the cell `find(θ1, θ2)` reads at the same place."""
        self.info = info
        span = _reach(info)
        self.arms.x_range.update(start=-span, end=span)
        self.arms.y_range.update(start=-span, end=span)
        cell = None if self.cell is None else find(self.cell.theta1, self.cell.theta2)
        if self.layout.visible and cell is not None:
            self.open(cell)

    def open(self, cell: Cell) -> None:
        """Simulate the cell's start and play it, replacing whatever played before."""
        self.cell = cell
        self.swing = swing(
            cell.theta1, cell.theta2, cell.flip_time, self.info.physics, self.info.t_max
        )
        self.trace_source.data = {
            "t": self.swing.times,
            "theta1": self.swing.theta1,
            "theta2": self.swing.theta2,
        }
        flip = self.swing.flip_time
        self.flip_mark.visible = math.isfinite(flip)
        if math.isfinite(flip):
            self.flip_mark.location = flip
        when = f"flips at {flip:.4g} s" if math.isfinite(flip) else cell.status_name
        self.caption.text = (
            f"start θ1 = {cell.theta1:.5f}, θ2 = {cell.theta2:.5f} rad, from rest: {when}; "
            f"showing 0 to {self.swing.times[-1]:.3g} s"
        )
        self.layout.visible = True
        self.frame = 0
        if self._callback is None:
            self._callback = self.doc.add_periodic_callback(self._step, round(1000 / PLAYBACK_FPS))

    def _step(self) -> None:
        if self.swing is None:
            return
        k = self.frame % len(self.swing.times)
        x, y = self.swing.arms(k)
        self.arm_source.data = {"x": x, "y": y}
        flip = self.swing.flip_index
        self.arm_line.glyph.line_color = (
            FLIPPED_COLOUR if flip is not None and k >= flip else ARM_COLOUR
        )
        self.now_mark.location = float(self.swing.times[k])
        self.frame = k + 1


def _reach(info: MapInfo) -> float:
    """Half the arms' plot (m): a little more than both arms end to end."""
    return 1.1 * (info.physics.length + (info.physics.length2 or info.physics.length))
