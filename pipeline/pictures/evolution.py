"""The map as its horizon grows, from one stored map alone (no integration)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from pipeline.pictures.colours import FLIPPED, PENDING, PENDING_RGBA, ColourScale, shade_classes
from pipeline.pictures.maps import MapInfo

__all__ = ["evolution_frames", "evolution_horizons"]


def evolution_frames(
    classes: npt.NDArray[np.uint8],
    u: npt.NDArray[np.floating],
    scale: ColourScale,
    horizons: Sequence[float],
) -> list[npt.NDArray[np.uint8]]:
    """RGBA frames (rows ascending in θ2) of the pixels flipped by each horizon t_k (s).

    A pixel counts as flipped by t_k when it is a flipping pixel whose mean flip time (the
    colour coordinate's) is at most t_k; the rest are black, not-computed pixels grey.
    """
    flipped = (classes == FLIPPED) & np.isfinite(u)
    flip_time = np.full(u.shape, np.inf)
    flip_time[flipped] = u[flipped] if scale.scheme == "linear" else np.power(10.0, u[flipped])
    frames = []
    for horizon in horizons:
        shown = np.where(flip_time <= horizon, FLIPPED, 1).astype(np.uint8)
        frame = shade_classes(shown, u, scale)
        frame[classes == PENDING] = PENDING_RGBA
        frames.append(frame)
    return frames


def evolution_horizons(
    info: MapInfo, frames: int, spacing: str = "linear", first: float | None = None
) -> list[float]:
    """The horizons (s) of `frames` frames up to the map's t_max: evenly spaced (`linear`), or
    evenly in log t (`log`) from `first`, the first horizon the map was computed to before its
    extensions (else from one sqrt(l/g)). ValueError for another spacing."""
    if spacing == "linear":
        return [info.t_max * (k + 1) / frames for k in range(frames)]
    if spacing != "log":
        raise ValueError(f"linear or log, got {spacing!r}")
    if first is None or not 0 < first < info.t_max:
        first = min(info.time_unit, info.t_max / frames)
    return [float(t) for t in np.geomspace(first, info.t_max, frames)]
