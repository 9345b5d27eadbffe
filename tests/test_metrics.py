"""The metric seam: array specs in write order, the flip-time metric, and a metric's failure."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import tiny_config

import kernels
from pipeline.compute.tasks import compute_tile
from pipeline.config import load_job
from pipeline.metrics import (
    CONTINUATION,
    DONE_ARRAY,
    FLIP_TIME,
    HORIZON,
    STATUS_FLIPPED,
    STATUS_NO_FLIP,
    ArraySpec,
    Metric,
    job_metrics,
    skip_mask,
    status_codes,
    write_order,
)
from pipeline.tiling import plan_tiles


def _job(tmp_path: Path):
    return load_job(tiny_config(tmp_path / "s.zarr"))


def _nan_flip_time(job, theta1, theta2):
    # A flip-time metric whose kernel returned NaN for one cell.
    flip_time = np.full(theta1.shape, 1.25)
    flip_time[7] = math.nan
    return {"flip_time": flip_time, "status": status_codes(flip_time, np.zeros(theta1.shape, bool))}


def _constant(job, theta1, theta2):
    return {"extra": np.full(theta1.shape, 7.0)}


EXTRA = Metric("extra", (ArraySpec("extra", "float32", math.nan, "seven", "s"),), _constant)


def test_status_codes() -> None:
    flip = np.array([1.5, math.inf, math.inf, 0.25])
    island = np.array([False, False, True, False])
    assert status_codes(flip, island).tolist() == [1, 2, 3, 1]


def test_status_codes_refuse_nan() -> None:
    # NaN means "not computed" in the store: a kernel NaN must not become "no flip" (2).
    flip = np.array([1.5, math.nan, math.inf, math.nan])
    with pytest.raises(ValueError, match=r"NaN for 2 of 4 cells"):
        status_codes(flip, np.zeros(4, dtype=bool))
    with pytest.raises(ValueError, match="NaN"):
        status_codes(flip, np.ones(4, dtype=bool))  # not even inside the island


def test_flip_time_metric_is_the_kernel_and_the_island(tmp_path: Path) -> None:
    job = _job(tmp_path)
    rng = np.random.default_rng(5)
    theta1, theta2 = rng.uniform(-math.pi, math.pi, (2, 300))
    values = FLIP_TIME.compute(job, theta1, theta2)
    expected = kernels.flip_times(theta1, theta2, **job.kernel_kwargs())
    np.testing.assert_array_equal(values["flip_time"], expected)
    island = kernels.never_flips(theta1, theta2, **job.island_kwargs())
    np.testing.assert_array_equal(values["status"], status_codes(expected, island))
    np.testing.assert_array_equal(skip_mask(job, job_metrics(job))(theta1, theta2), island)


def test_the_done_array_is_written_last() -> None:
    # The horizon just before the marker: a cell's values are all in place when it says so.
    assert [spec.name for spec in write_order([FLIP_TIME, EXTRA])] == [
        "extra",
        "flip_time",
        CONTINUATION,
        HORIZON,
        DONE_ARRAY,
    ]
    with pytest.raises(ValueError, match="exactly one metric"):
        write_order([EXTRA])
    with pytest.raises(ValueError, match="must be the last array"):
        Metric("bad", tuple(reversed(FLIP_TIME.arrays)), _constant)


def test_a_metric_without_skip_makes_every_cell_cost(tmp_path: Path) -> None:
    assert skip_mask(_job(tmp_path), [FLIP_TIME, EXTRA]) is None


def test_a_kernel_nan_fails_the_tile_naming_it(tmp_path: Path) -> None:
    job = _job(tmp_path)
    tile = plan_tiles(job.grid)[6]
    nan_metric = Metric("flip_time", FLIP_TIME.arrays, _nan_flip_time)
    with pytest.raises(ValueError, match=r"tile \(row 1, col 2; cells 8:16 x 16:24\) not written"):
        compute_tile(job, tile, [nan_metric])
    values = compute_tile(job, tile, [FLIP_TIME, EXTRA])
    assert {name: array.shape for name, array in values.items()} == {
        name: tile.shape for name in ("flip_time", HORIZON, "status", "extra")
    } | {CONTINUATION: (*tile.shape, len(kernels.STATE_FIELDS))}
    assert set(np.unique(values["status"])) <= {STATUS_FLIPPED, STATUS_NO_FLIP, 3}


def test_a_flip_just_before_t_max_may_round_up_in_float32(tmp_path: Path) -> None:
    # float32(3.4) > 3.4: a flip at 3.3999999 s is stored as float32(3.4), which is fine.
    job = load_job(tiny_config(tmp_path / "s.zarr", flip={"t_max": 3.4}))
    theta1, theta2 = np.array([2.0]), np.array([2.5])
    values = {
        "flip_time": np.array([np.float32(3.4)]),
        CONTINUATION: np.full((1, len(kernels.STATE_FIELDS)), np.nan),
        HORIZON: np.array([3.4]),
        "status": np.array([STATUS_FLIPPED]),
    }
    assert float(np.float32(3.4)) > 3.4
    assert FLIP_TIME.check(job, theta1, theta2, values) == []
    values["flip_time"] = np.array([np.float32(3.5)])
    assert FLIP_TIME.check(job, theta1, theta2, values) == [
        "1 flipped cells without a flip time in [0, t_max]"
    ]


def test_every_metric_name_a_job_may_give_has_a_metric(tmp_path: Path) -> None:
    from typing import get_args

    from pipeline.config import MetricName

    for name in get_args(MetricName):
        names = list(dict.fromkeys(["flip_time", name]))
        job = load_job(tiny_config(tmp_path / "s.zarr") | {"metrics": names})
        assert name in [metric.name for metric in job_metrics(job)]
        assert write_order(job_metrics(job))[-1].name == DONE_ARRAY
