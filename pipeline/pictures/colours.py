"""Colour schemes: flip time (s) to RGBA, as a fixed function of time across images.

A map pixel is one of three classes: not computed yet (NaN in the store), no flip by t_max
(inf, which includes the energy island) or flipped. Flipped pixels are coloured by a *colour
coordinate* u(t): log10 t for the log and Heyl schemes, t for the linear one. Renders average u
over the cells of a pixel (datashader's mean), so the colour of a pixel is the colour of the
geometric (or arithmetic) mean flip time of its flipping cells.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import colorcet
import numpy as np
import numpy.typing as npt

Scheme = Literal["log", "linear", "heyl"]
SCHEMES: tuple[Scheme, ...] = ("log", "linear", "heyl")

NO_FLIP_RGBA = (0, 0, 0, 255)
PENDING_RGBA = (128, 128, 128, 255)
# Cells the certainty layer flags are drawn towards this dark grey (darker than "pending", and
# it stands out on the palette's bright late flips), by the pixel's fraction of flagged cells.
FLAGGED_RGBA = (70, 70, 70, 255)
FLAGGED_WEIGHT = 1.0
# Heyl's bands in units of sqrt(l/g), and his colours for them (green, red, purple, blue).
HEYL_BANDS = (10.0, 100.0, 1000.0, 10000.0)
HEYL_RGB = ((0, 170, 0), (210, 30, 30), (150, 40, 170), (30, 80, 220))

# A pixel's class: the plurality of its cells, ties going to the first in this order, so that a
# pixel half in the island is black (as the median flip time would say).
PENDING, NO_FLIP, FLIPPED = 0, 1, 2


@dataclass(frozen=True)
class ColourScale:
    """How flip times map to colours.

    span: (lo, hi) flip times in s at the two ends of the colormap (clipped beyond);
    time_unit: sqrt(l/g) in s, the unit of Heyl's bands; cmap: a colorcet palette name.
    """

    scheme: Scheme = "log"
    span: tuple[float, float] = (1.0, 25.0)
    time_unit: float = 1.0
    cmap: str = "bmy"

    def __post_init__(self) -> None:
        if self.scheme not in SCHEMES:
            raise ValueError(f"scheme: expected one of {SCHEMES}, got {self.scheme!r}")
        lo, hi = self.span
        if not (0 < lo < hi < math.inf):
            raise ValueError(f"span: expected 0 < lo < hi (s), got {self.span}")
        if not self.time_unit > 0:
            raise ValueError(f"time_unit: expected > 0 s, got {self.time_unit}")
        if self.cmap not in colorcet.palette:
            raise ValueError(f"cmap: {self.cmap!r} is not a colorcet palette")

    def palette(self) -> npt.NDArray[np.uint8]:
        """The colours of flipped pixels, (n, 3) uint8, earliest first."""
        if self.scheme == "heyl":
            return np.array(HEYL_RGB, dtype=np.uint8)
        hexes = colorcet.palette[self.cmap]
        return np.array([[int(h[i : i + 2], 16) for i in (1, 3, 5)] for h in hexes], np.uint8)

    def coordinate(self, times: npt.ArrayLike) -> npt.NDArray[np.float32]:
        """The colour coordinate u(t) of flip times (s); NaN where t is not finite."""
        t = np.asarray(times, dtype=np.float32)
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.log10(t) if self.scheme != "linear" else t.copy()
        u[~np.isfinite(t)] = np.nan
        return u

    def index(self, u: npt.ArrayLike) -> npt.NDArray[np.intp]:
        """Palette index of colour coordinates u (finite ones; others give 0)."""
        u = np.asarray(u, dtype=np.float64)
        finite = np.isfinite(u)
        u = np.where(finite, u, 0.0)
        if self.scheme == "heyl":
            edges = np.log10(np.array(HEYL_BANDS[:-1]) * self.time_unit)
            return np.searchsorted(edges, u, side="left")
        lo, hi = self.span
        if self.scheme == "log":
            lo, hi = math.log10(lo), math.log10(hi)
        n = len(self.palette())
        i = np.floor((u - lo) / (hi - lo) * n).astype(np.intp)
        return np.where(finite, np.clip(i, 0, n - 1), 0)


def shade_classes(
    classes: npt.NDArray[np.integer], u: npt.NDArray[np.floating], scale: ColourScale
) -> npt.NDArray[np.uint8]:
    """RGBA (…, 4) uint8 from pixel classes (PENDING, NO_FLIP, FLIPPED) and colour coordinates."""
    rgba = np.empty(classes.shape + (4,), dtype=np.uint8)
    rgba[...] = NO_FLIP_RGBA
    rgba[classes == PENDING] = PENDING_RGBA
    flipped = classes == FLIPPED
    rgba[flipped, :3] = scale.palette()[scale.index(u[flipped])]
    return rgba


def shade_times(times: npt.ArrayLike, scale: ColourScale) -> npt.NDArray[np.uint8]:
    """RGBA (…, 4) uint8 of flip times (s) cell by cell: NaN grey, inf black, else the palette."""
    t = np.asarray(times, dtype=np.float32)
    classes = np.full(t.shape, FLIPPED, dtype=np.uint8)
    classes[np.isinf(t)] = NO_FLIP
    classes[np.isnan(t)] = PENDING
    return shade_classes(classes, scale.coordinate(t), scale)


def classify_fractions(
    pending: npt.NDArray[np.floating], no_flip: npt.NDArray[np.floating]
) -> npt.NDArray[np.uint8]:
    """Pixel classes from the fractions of a pixel's cells that are pending and never flip."""
    # Pixels outside the stored map come back from datashader as NaN: show them as pending.
    pending = np.nan_to_num(pending, nan=1.0)
    no_flip = np.nan_to_num(no_flip, nan=0.0)
    flipped = 1.0 - pending - no_flip
    classes = np.full(np.shape(pending), FLIPPED, dtype=np.uint8)
    classes[no_flip >= flipped] = NO_FLIP
    classes[(pending >= no_flip) & (pending >= flipped)] = PENDING
    return classes


def grey_flagged(
    rgba: npt.NDArray[np.uint8], flagged: npt.NDArray[np.floating]
) -> npt.NDArray[np.uint8]:
    """RGBA with each pixel greyed by its fraction of flagged cells (NaN: none computed)."""
    weight = FLAGGED_WEIGHT * np.nan_to_num(np.asarray(flagged, dtype=np.float64), nan=0.0)
    grey = np.array(FLAGGED_RGBA, dtype=np.float64)
    out = rgba.astype(np.float64) * (1 - weight[..., None]) + grey * weight[..., None]
    return np.round(out).astype(np.uint8)
