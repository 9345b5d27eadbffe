"""Why the buds never flip: find them on a stored map, measure them, compare them with the sea.

A no-flip region is a connected region (4-neighbours) of cells that never flip by t_max although
energy allows it (status 2: outside the energy island); regions smaller than `min_cells` are
dropped (late flippers scattered in the sea). A region is a *bud* when it reaches away from the
island: its deepest cell lies below the island's energy threshold by at least `depth` of the
map's largest such distance (island_margin, J). The other regions hug the island's edge, where
the excess energy is small and flips come late; they are summarised together as the edge. For
each bud, for the edge and for the chaotic sea (the cells that flip) the distribution of MEGNO
and of the Lyapunov exponent is summarised by quantiles; `plot_buds` draws the flip map, the MEGNO
map and Poincare sections of one bud start and one sea start side by side.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = ["QUANTILES", "Bud", "BudReport", "find_buds", "measure_buds"]

QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)
_FLIPPED, _NO_FLIP = 1, 2


@dataclass(frozen=True)
class Bud:
    """One bud: its cells (rows along θ2, columns along θ1), area and indicator quantiles."""

    label: int
    rows: npt.NDArray[np.intp]
    cols: npt.NDArray[np.intp]
    area: float  # rad^2
    fraction: float  # of the map's area
    centre: tuple[float, float]  # mean (θ1, θ2) of its cells, rad
    regular: float  # fraction of its cells with MEGNO below the threshold
    megno: tuple[float, ...]  # at QUANTILES
    lyapunov: tuple[float, ...]  # 1/s, at QUANTILES


@dataclass(frozen=True)
class BudReport:
    """The buds of a map, largest first, and the chaotic sea's indicator quantiles."""

    buds: tuple[Bud, ...]
    edge: Bud | None  # the no-flip regions along the island's edge, together (label 0)
    dropped: int  # no-flip regions below min_cells
    sea_cells: int
    sea_regular: float
    sea_megno: tuple[float, ...]
    sea_lyapunov: tuple[float, ...]
    threshold: float


def find_buds(status: npt.NDArray[np.integer], min_cells: int) -> tuple[list[np.ndarray], int]:
    """Connected regions of no-flip cells (status 2) with at least min_cells cells, largest
    first, each as an array of flat indices; and how many smaller regions were dropped."""
    candidate = np.asarray(status) == _NO_FLIP
    rows, cols = candidate.shape
    seen = np.zeros_like(candidate)
    regions: list[np.ndarray] = []
    dropped = 0
    for start in np.flatnonzero(candidate):
        if seen.flat[start]:
            continue
        seen.flat[start] = True
        queue, members = deque([start]), []
        while queue:
            cell = queue.popleft()
            members.append(cell)
            r, c = divmod(int(cell), cols)
            for rr, cc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
                if 0 <= rr < rows and 0 <= cc < cols and candidate[rr, cc] and not seen[rr, cc]:
                    seen[rr, cc] = True
                    queue.append(rr * cols + cc)
        if len(members) >= min_cells:
            regions.append(np.sort(np.array(members)))
        else:
            dropped += 1
    regions.sort(key=len, reverse=True)
    return regions, dropped


def _quantiles(values: npt.NDArray) -> tuple[float, ...]:
    if values.size == 0:
        return tuple(float("nan") for _ in QUANTILES)
    return tuple(float(q) for q in np.quantile(values, QUANTILES))


def measure_buds(
    status: npt.NDArray[np.integer],
    megno: npt.NDArray[np.floating],
    lyapunov: npt.NDArray[np.floating],
    margin: npt.NDArray[np.floating],
    theta1: npt.NDArray[np.floating],
    theta2: npt.NDArray[np.floating],
    threshold: float,
    min_cells: int,
    depth: float = 0.25,
) -> BudReport:
    """The buds of a map (arrays (θ2, θ1) and their cell-centre coordinates, rad) and the sea.

    `margin`: `kernels.island_margin` of the cells (J, > 0 in the island); `threshold`: the
    MEGNO value below which an orbit counts as regular; `depth`: see the module's docstring.
    Buds come largest first (of a mirror pair, the one at positive θ1 first).
    """
    status = np.asarray(status)
    megno = np.asarray(megno, dtype=np.float64)
    lyapunov = np.asarray(lyapunov, dtype=np.float64)
    margin = np.asarray(margin, dtype=np.float64)
    cell_area = abs(float(theta1[1] - theta1[0]) * float(theta2[1] - theta2[0]))
    regions, dropped = find_buds(status, min_cells)
    deepest = float(margin.min())

    def summary(label: int, flat: npt.NDArray[np.intp]) -> Bud:
        rows, cols = np.unravel_index(flat, status.shape)
        return Bud(
            label=label,
            rows=rows,
            cols=cols,
            area=len(flat) * cell_area,
            fraction=len(flat) / status.size,
            centre=(float(theta1[cols].mean()), float(theta2[rows].mean())),
            regular=float(np.mean(megno[rows, cols] < threshold)),
            megno=_quantiles(megno[rows, cols]),
            lyapunov=_quantiles(lyapunov[rows, cols]),
        )

    deep = [r for r in regions if deepest < 0 and margin.flat[r].min() <= depth * deepest]
    shallow = [r for r in regions if not any(r is d for d in deep)]
    deep.sort(key=lambda r: (-len(r), -float(theta1[r % status.shape[1]].mean())))
    buds = tuple(summary(label, flat) for label, flat in enumerate(deep, start=1))
    edge = summary(0, np.sort(np.concatenate(shallow))) if shallow else None
    sea = status == _FLIPPED
    return BudReport(
        buds=buds,
        edge=edge,
        dropped=dropped,
        sea_cells=int(sea.sum()),
        sea_regular=float(np.mean(megno[sea] < threshold)) if sea.any() else float("nan"),
        sea_megno=_quantiles(megno[sea]),
        sea_lyapunov=_quantiles(lyapunov[sea]),
        threshold=threshold,
    )
