"""The colour key of a render: a small separate PNG with real time axes.

Kept apart from the map so that map images stay one colour per pixel (tileable, and testable
pixel by pixel) while the key gets proper matplotlib axes: seconds below, sqrt(l/g) above.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.cm import ScalarMappable
from matplotlib.colors import BoundaryNorm, ListedColormap, LogNorm, Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from pipeline.pictures.colours import HEYL_BANDS, NO_FLIP_RGBA, PENDING_RGBA, ColourScale


def write_legend(scale: ColourScale, t_max: float, path: str | Path) -> Path:
    """Write the colour key for `scale` (flip times in s; t_max in s) as a PNG."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure = Figure(figsize=(6.4, 1.9), dpi=100, layout="constrained")
    axes = figure.add_subplot()
    colours = ListedColormap(scale.palette() / 255.0)
    unit = scale.time_unit
    if scale.scheme == "heyl":
        edges = np.array([0.0, *HEYL_BANDS]) * unit
        norm = BoundaryNorm(edges, colours.N)
        bar = figure.colorbar(
            _mappable(colours, norm), cax=axes, orientation="horizontal", spacing="uniform"
        )
        bar.set_ticks(edges)
        bar.set_ticklabels(["0"] + [f"{b:g} √(l/g)\n{b * unit:.3g} s" for b in HEYL_BANDS])
        axes.set_xlabel("first flip within")
    else:
        lo, hi = scale.span
        norm = LogNorm(lo, hi) if scale.scheme == "log" else Normalize(lo, hi)
        figure.colorbar(_mappable(colours, norm), cax=axes, orientation="horizontal")
        axes.set_xlabel("first flip time (s)")
        top = axes.secondary_xaxis("top", functions=(lambda t: t / unit, lambda u: u * unit))
        top.set_xlabel(f"first flip time (√(l/g) = {unit:.3g} s)")
    figure.legend(
        handles=[
            Patch(color=np.array(NO_FLIP_RGBA) / 255, label=f"no flip by t_max = {t_max:g} s"),
            Patch(color=np.array(PENDING_RGBA) / 255, label="not computed yet"),
        ],
        loc="outside lower center",
        ncols=2,
        frameon=False,
    )
    figure.savefig(path)
    return path


def _mappable(colours: ListedColormap, norm: Normalize) -> ScalarMappable:
    return ScalarMappable(norm=norm, cmap=colours)
