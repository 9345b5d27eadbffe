"""A view is a link: the page's query string carries its window, layer and colour scale.

`?theta1=1.60,1.62&theta2=1.20,1.22&layer=flip_time&scale=log` opens that view; the page keeps
its own URL current as the user pans and zooms (URL_SYNC, run by the browser through
`history.replaceState`, so no reload and no history entry per step). Numbers are written with
JavaScript's shortest round-trip form, so a link to a 1e-9 rad window opens that window exactly.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

from bokeh.document import Document

from pipeline.pictures import Window

__all__ = ["URL_SYNC", "Link", "parse_link", "read_link"]

log = logging.getLogger(__name__)

URL_SYNC = """
const url = new URL(window.location.href);
url.searchParams.set("theta1", `${x.start},${x.end}`);
url.searchParams.set("theta2", `${y.start},${y.end}`);
url.searchParams.set("layer", layer.value);
url.searchParams.set("scale", scale.value);
window.history.replaceState(null, "", url.toString());
"""


@dataclass(frozen=True)
class Link:
    """What a page's URL asked for; None where it said nothing (or nothing usable)."""

    window: Window | None = None
    layer: str | None = None
    scale: str | None = None


def _pair(text: str) -> tuple[float, float]:
    low, high = (float(part) for part in text.split(","))
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise ValueError(f"expected low,high with low < high, got {text!r}")
    return low, high


def parse_link(arguments: dict[str, str]) -> Link:
    """The view a query's arguments name; a malformed window is ignored (logged), not fatal."""
    window = None
    if "theta1" in arguments and "theta2" in arguments:
        try:
            window = Window(_pair(arguments["theta1"]), _pair(arguments["theta2"]))
        except ValueError as exc:
            log.warning("ignoring the link's window: %s", exc)
    return Link(window, arguments.get("layer"), arguments.get("scale"))


def read_link(doc: Document) -> Link:
    """The link a page was opened with (nothing for a document without a browser request)."""
    context = doc.session_context
    request = getattr(context, "request", None) if context is not None else None
    if request is None:
        return Link()
    arguments = {
        name: values[-1].decode() if isinstance(values[-1], bytes) else str(values[-1])
        for name, values in request.arguments.items()
        if values
    }
    return parse_link(arguments)
