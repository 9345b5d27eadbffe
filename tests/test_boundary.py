"""Box counting and basin entropy on synthetic maps whose boundary dimension is known."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.experiments.boundary import basin_entropy, boundary_cells, box_count, box_sizes

LEVELS = 7  # maps of 3^7 = 2187 cells a side, boxes of 3^j cells


def _ternary_ones(index: np.ndarray, levels: int) -> np.ndarray:
    """Which ternary digits (of `levels`) of each index are 1, as a (levels, n) array."""
    return np.array([(index // 3**k) % 3 == 1 for k in range(levels)])


def _disc(n: int) -> np.ndarray:
    y, x = (np.mgrid[0:n, 0:n] + 0.5) / n
    return ((x - 0.52) ** 2 + (y - 0.47) ** 2 < 0.3**2).astype(np.int8)


def _cantor_comb(levels: int) -> np.ndarray:
    # Columns in the middle-thirds Cantor set: the boundary is C x [0, 1], D = 1 + log 2/log 3.
    columns = ~_ternary_ones(np.arange(3**levels), levels).any(axis=0)
    return np.broadcast_to(columns, (3**levels, 3**levels)).astype(np.int8)


def _carpet(levels: int) -> np.ndarray:
    # The Sierpinski carpet's holes: the boundary closes onto the carpet, D = log 8/log 3.
    ones = _ternary_ones(np.arange(3**levels), levels)
    return (ones[:, :, None] & ones[:, None, :]).any(axis=0).astype(np.int8)


# From 3 cells: below that the constructions stop being self-similar (their smallest holes and
# intervals are one cell).
POWERS_OF_THREE = [3, 9, 27, 81]


@pytest.mark.parametrize(
    ("name", "expected"),
    [("disc", 1.0), ("cantor comb", 1 + math.log(2) / math.log(3)), ("carpet", math.log(8, 3))],
)
def test_box_counting_finds_the_known_dimension(name: str, expected: float) -> None:
    labels = {"disc": _disc(3**LEVELS), "cantor comb": _cantor_comb(LEVELS)}.get(name)
    labels = _carpet(LEVELS) if labels is None else labels
    result = box_count(labels, POWERS_OF_THREE)
    assert result.dimension == pytest.approx(expected, abs=0.04), result
    assert result.dimension_error < 0.05
    assert all(abs(local - expected) < 0.06 for local in result.local), result.local


def test_box_sizes_are_powers_of_two_leaving_enough_boxes() -> None:
    assert box_sizes((512, 300)) == [1, 2, 4, 8, 16]
    with pytest.raises(ValueError, match="one outcome only"):
        box_count(np.zeros((64, 64), dtype=int))
    with pytest.raises(ValueError, match="two box sizes"):
        box_count(_disc(64), [4])


def test_boundary_cells_mark_each_edge_once() -> None:
    labels = np.zeros((4, 6), dtype=int)
    labels[:, 3:] = 1
    assert boundary_cells(labels).sum() == 4  # the cells left of the edge, one per row
    assert boundary_cells(labels)[:, 2].all()


def test_basin_entropy_of_a_straight_edge_is_its_boxes_split() -> None:
    labels = np.zeros((50, 50), dtype=int)
    labels[:, 22:] = 1  # boxes 20..24 hold 2 cells of one class and 3 of the other
    result = basin_entropy(labels, box=5)
    split = -(0.4 * math.log(0.4) + 0.6 * math.log(0.6))
    assert result.boundary_boxes == 10 and result.boxes == 100 and result.classes == 2
    assert result.s_bb == pytest.approx(split)
    assert result.s_b == pytest.approx(split / 10)
    assert not result.fractal_by_criterion


def test_basin_entropy_tells_riddled_from_smooth_three_basin_maps() -> None:
    y, x = (np.mgrid[0:300, 0:300] + 0.5) / 300
    sectors = (np.floor(3 * (np.arctan2(y - 0.5, x - 0.5) + math.pi) / (2 * math.pi))).astype(int)
    smooth = basin_entropy(sectors, box=5)
    assert smooth.classes == 3 and smooth.s_bb < math.log(2)
    riddled = basin_entropy(np.random.default_rng(1).integers(0, 3, (300, 300)), box=5)
    assert riddled.fractal_by_criterion and riddled.s_b == pytest.approx(riddled.s_bb)
    assert riddled.s_bb == pytest.approx(math.log(3), abs=0.15)
