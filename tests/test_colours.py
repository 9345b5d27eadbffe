"""Colour scales: a fixed, monotonic function of flip time; fixed colours for NaN and inf."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from pipeline.pictures.colours import (
    FLIPPED,
    NO_FLIP,
    NO_FLIP_RGBA,
    PENDING,
    PENDING_RGBA,
    SCHEMES,
    ColourScale,
    classify_fractions,
    shade_times,
)

UNIT = np.sqrt(1 / 9.81)
times = st.lists(st.floats(0.01, 1e5, allow_nan=False), min_size=2, max_size=50)


@pytest.mark.parametrize("scheme", SCHEMES)
@given(values=times)
def test_palette_index_never_decreases_with_flip_time(scheme: str, values: list[float]) -> None:
    scale = ColourScale(scheme=scheme, span=(UNIT, 25.0), time_unit=UNIT)
    t = np.sort(np.array(values, dtype=np.float32))
    assert np.all(np.diff(scale.index(scale.coordinate(t))) >= 0)


def test_log_scale_spans_the_palette_end_to_end() -> None:
    scale = ColourScale(span=(1.0, 100.0))
    index = scale.index(scale.coordinate([0.5, 1.0, 10.0, 99.99, 1000.0]))
    assert list(index) == [0, 0, 128, 255, 255]


def test_heyl_bands_split_at_10_100_1000_sqrt_l_over_g() -> None:
    scale = ColourScale(scheme="heyl", span=(UNIT, 25.0), time_unit=UNIT)
    t = np.array([9.9, 10.1, 99, 101, 999, 1001, 9999]) * UNIT
    assert list(scale.index(scale.coordinate(t))) == [0, 1, 1, 2, 2, 3, 3]


@pytest.mark.parametrize("scheme", SCHEMES)
def test_not_computed_is_grey_no_flip_black_and_flips_neither(scheme: str) -> None:
    scale = ColourScale(scheme=scheme, span=(0.3, 25.0), time_unit=UNIT)
    rgba = shade_times(np.array([np.nan, np.inf, 0.01, 1.0, 5.0, 25.0, 1e4]), scale)
    assert tuple(rgba[0]) == PENDING_RGBA
    assert tuple(rgba[1]) == NO_FLIP_RGBA
    for colour in rgba[2:]:
        assert tuple(colour) not in (PENDING_RGBA, NO_FLIP_RGBA)


def test_colour_is_a_fixed_function_of_time_not_of_the_image() -> None:
    scale = ColourScale(span=(0.3, 25.0))
    alone = shade_times(np.array([2.0]), scale)
    among = shade_times(np.array([2.0, 0.4, 24.0, np.inf]), scale)
    assert np.array_equal(alone[0], among[0])


def test_pixel_class_is_the_plurality_ties_to_pending_then_no_flip() -> None:
    pending = np.array([0.0, 0.0, 0.5, 0.6, 0.2, np.nan])
    no_flip = np.array([0.0, 0.5, 0.5, 0.0, 0.3, np.nan])
    assert list(classify_fractions(pending, no_flip)) == [
        FLIPPED,
        NO_FLIP,
        PENDING,
        PENDING,
        FLIPPED,
        PENDING,  # outside the stored map
    ]


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"scheme": "rainbow"}, "scheme"),
        ({"span": (5.0, 1.0)}, "span"),
        ({"span": (0.0, 1.0)}, "span"),
        ({"time_unit": -1.0}, "time_unit"),
        ({"cmap": "no-such-palette"}, "cmap"),
    ],
)
def test_bad_scales_are_refused_naming_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        ColourScale(**kwargs)
