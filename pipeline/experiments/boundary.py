"""The geometry of a basin boundary on a gridded map: box counting and basin entropy.

Pure numpy on an integer label map (one outcome class per cell, rows along theta2), tested on
synthetic maps of known boundary dimension (tests/test_boundary.py): a disc's edge (D = 1), a
Weierstrass graph (D = 2 + log a / log b) and a fat map (a positive fraction of mixed boxes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = [
    "BasinEntropy",
    "BoxCount",
    "basin_entropy",
    "boundary_cells",
    "box_count",
    "box_sizes",
]

Labels = npt.NDArray[np.integer]


@dataclass(frozen=True)
class BoxCount:
    """Boxes of each size (cells) that hold more than one outcome, and the dimension fitted.

    `local` holds the slope between consecutive sizes: a boundary dimension that changes with
    the resolution shows there rather than in one number. `dimension_error` is the standard
    error of the least-squares slope.
    """

    sizes: tuple[int, ...]
    boxes: tuple[int, ...]
    mixed: tuple[int, ...]
    dimension: float
    dimension_error: float
    local: tuple[float, ...]


@dataclass(frozen=True)
class BasinEntropy:
    """Daza et al. (2016): mean Gibbs entropy per box (S_b) and per boundary box (S_bb).

    S_bb > ln 2 is a sufficient condition for a fractal boundary; with two outcomes S_bb can
    never exceed ln 2, so the test needs three or more classes.
    """

    box: int
    classes: int
    boxes: int
    boundary_boxes: int
    s_b: float
    s_bb: float

    @property
    def fractal_by_criterion(self) -> bool:
        """Whether S_bb > ln 2 (the sufficient condition of Daza et al.)."""
        return self.s_bb > np.log(2)


def box_sizes(shape: tuple[int, int], smallest: int = 1, fewest_boxes: int = 16) -> list[int]:
    """Powers of two from `smallest` while the map holds at least `fewest_boxes` boxes a side."""
    sizes, size = [], smallest
    while min(shape) // size >= fewest_boxes:
        sizes.append(size)
        size *= 2
    return sizes


def _blocks(labels: Labels, size: int) -> npt.NDArray:
    # Whole boxes only: the ragged edge of a map that size does not divide is dropped.
    rows, cols = (n // size for n in labels.shape)
    cut = labels[: rows * size, : cols * size]
    return cut.reshape(rows, size, cols, size).swapaxes(1, 2).reshape(rows, cols, size * size)


def boundary_cells(labels: Labels) -> npt.NDArray[np.bool_]:
    """Cells with a neighbour (right or below, so each edge once) of another class."""
    edge = np.zeros(labels.shape, dtype=bool)
    right = labels[:, 1:] != labels[:, :-1]
    down = labels[1:, :] != labels[:-1, :]
    edge[:, :-1] |= right
    edge[:-1, :] |= down
    return edge


def _covering(edge: npt.NDArray[np.bool_], size: int) -> tuple[int, int]:
    blocks = _blocks(edge, size)
    return int(blocks.shape[0] * blocks.shape[1]), int(blocks.any(axis=2).sum())


def box_count(labels: Labels, sizes: list[int] | None = None) -> BoxCount:
    """Box-counting dimension of the boundary between outcome classes of a label map.

    A box of `size` x `size` cells is on the boundary when it holds a boundary cell (one whose
    neighbour is of another class); with N(s) such boxes at size s, D is minus the slope of
    log N against log s (least squares). Sizes default to 1, 2, 4, ... cells.
    """
    labels = np.asarray(labels)
    if labels.ndim != 2:
        raise ValueError(f"labels: expected a 2-D map, got shape {labels.shape}")
    sizes = box_sizes(labels.shape) if sizes is None else sizes
    if len(sizes) < 2:
        raise ValueError(f"need at least two box sizes, got {sizes} for a {labels.shape} map")
    edge = boundary_cells(labels)
    counts = [_covering(edge, size) for size in sizes]
    boxes, mixed = zip(*counts, strict=True)
    if min(mixed) == 0:
        raise ValueError("a box size finds no boundary: the map holds one outcome only")
    x, y = np.log(sizes), np.log(mixed)
    slope, intercept = np.polyfit(x, y, 1)
    fit = np.polyval([slope, intercept], x)
    if len(sizes) > 2:
        error = float(np.sqrt(np.sum((y - fit) ** 2) / (len(x) - 2) / np.sum((x - x.mean()) ** 2)))
    else:
        error = float("nan")
    local = tuple(float(-np.diff(y)[k] / np.diff(x)[k]) for k in range(len(sizes) - 1))
    return BoxCount(tuple(sizes), boxes, mixed, float(-slope), error, local)


def basin_entropy(labels: Labels, box: int = 5) -> BasinEntropy:
    """Basin entropy S_b and boundary basin entropy S_bb over boxes of `box` x `box` cells.

    In each box, p_j is the fraction of its cells in class j and S = -sum p_j ln p_j; S_b is
    the mean over all whole boxes, S_bb the mean over the boxes with S > 0 (Daza, Wagemakers,
    Georgeot, Guery-Odelin and Sanjuan, Sci. Rep. 6, 31416, 2016).
    """
    labels = np.asarray(labels)
    if labels.ndim != 2 or min(labels.shape) < box:
        raise ValueError(f"a {labels.shape} map holds no whole box of {box} x {box} cells")
    classes = np.unique(labels)
    blocks = _blocks(np.searchsorted(classes, labels), box)
    entropy = np.zeros(blocks.shape[:2])
    for k in range(classes.size):
        p = (blocks == k).mean(axis=2)
        with np.errstate(divide="ignore", invalid="ignore"):
            entropy -= np.where(p > 0, p * np.log(p), 0.0)
    boundary = entropy > 0
    n_boundary = int(boundary.sum())
    return BasinEntropy(
        box=box,
        classes=int(classes.size),
        boxes=int(entropy.size),
        boundary_boxes=n_boundary,
        s_b=float(entropy.mean()),
        s_bb=float(entropy[boundary].mean()) if n_boundary else 0.0,
    )
