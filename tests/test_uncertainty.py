"""The uncertainty exponent and the fat-fractal fit, on synthetic maps of known dimension."""

from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image

from pipeline.experiments.uncertainty import fit_uncertainty, plot_uncertainty, uncertainty_starts

EPSILONS = np.geomspace(1e-1, 1e-8, 15)
UNIT = ((0.0, 1.0), (0.0, 1.0))


def _uncertain(label, n: int, seed: int, window=UNIT) -> np.ndarray:
    a, b, ma, mb = uncertainty_starts(window, EPSILONS, n, seed)
    return label(ma, mb) != label(a, b)[:, None]


def _cantor_basins(x: np.ndarray, digits: int = 30) -> np.ndarray:
    # Two basins whose boundary is the middle-thirds Cantor set C: a point's label is the
    # parity of the ternary digit at which it first falls into a removed middle third.
    label = np.zeros(x.shape, dtype=np.int8)
    found = np.zeros(x.shape, dtype=bool)
    rest = np.asarray(x, dtype=np.float64).copy()
    for level in range(digits):
        rest *= 3
        digit = np.floor(rest)
        first = (digit == 1) & ~found
        label[first] = level % 2
        found |= first
        rest -= digit
    return label


def test_the_starts_keep_their_moved_copies_in_the_window() -> None:
    a, b, ma, mb = uncertainty_starts(((1.1, 2.2), (0.8, 1.7)), EPSILONS, 500, 3)
    assert ma.shape == mb.shape == (500, EPSILONS.size)
    distance = np.hypot(ma - a[:, None], mb - b[:, None])
    np.testing.assert_allclose(distance, np.broadcast_to(EPSILONS, distance.shape), rtol=1e-6)
    assert ma.min() >= 1.1 and ma.max() <= 2.2 and mb.min() >= 0.8 and mb.max() <= 1.7
    with pytest.raises(ValueError, match="too small"):
        uncertainty_starts(((0.0, 0.1), (0.0, 1.0)), EPSILONS, 10, 3)


def test_a_smooth_boundary_gives_dimension_one_and_no_fat_part() -> None:
    fit = fit_uncertainty(EPSILONS, _uncertain(lambda x, y: x + 0.3 * y < 0.6, 40_000, 1))
    assert fit.alpha == pytest.approx(1.0, abs=0.05) and fit.dimension == pytest.approx(1.0, 0.05)
    assert fit.alpha_error < 0.05
    assert fit.f0 < 3 * fit.f0_error + 1e-7
    assert fit.f0_bound < 3e-4 and fit.f0_bound >= fit.fractions[-1]
    assert all(abs(a - 1) < 0.15 for a in fit.local_alpha[:4]), fit.local_alpha  # many counts


def test_a_cantor_boundary_gives_its_dimension() -> None:
    # The comb (C x [0, 1]): f ~ eps^(1 - log 2/log 3), D = 1 + log 2/log 3 = 1.631.
    fit = fit_uncertainty(EPSILONS, _uncertain(lambda x, y: _cantor_basins(x), 40_000, 2))
    assert fit.dimension == pytest.approx(1 + math.log(2) / math.log(3), abs=0.06)
    assert fit.f0 < 3 * fit.f0_error + 1e-6


def test_a_fat_fraction_is_found_with_its_error() -> None:
    # Each start uncertain with probability f0 + A eps^beta: a fat fractal's law.
    rng = np.random.default_rng(4)
    law = 0.02 + 0.5 * EPSILONS**0.5
    table = rng.random((40_000, EPSILONS.size)) < law[None, :]
    fit = fit_uncertainty(EPSILONS, table)
    assert fit.f0 == pytest.approx(0.02, abs=3 * fit.f0_error) and fit.f0_significance > 10
    assert fit.beta == pytest.approx(0.5, abs=max(0.1, 3 * fit.beta_error))
    assert fit.alpha < 0.2  # a power law forced through it finds a nearly flat f


def test_the_plot_is_a_png(tmp_path) -> None:
    fit = fit_uncertainty(EPSILONS, _uncertain(lambda x, y: x < 0.5, 2000, 5), bootstrap=5)
    path = plot_uncertainty(fit, tmp_path / "f.png", "half plane")
    with Image.open(path) as image:
        assert image.format == "PNG" and image.size[0] > 500
    with pytest.raises(ValueError, match="expected"):
        fit_uncertainty(EPSILONS, np.zeros((10, 3), dtype=bool))
