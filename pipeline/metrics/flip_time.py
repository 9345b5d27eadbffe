"""The flip-time metric: the first flip time of each cell and its status code."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import numpy.typing as npt

import kernels
from pipeline.config import Job
from pipeline.metrics.base import DONE_ARRAY, ArraySpec, Cells, Metric

__all__ = [
    "FLIP_TIME",
    "LAST_STATES",
    "STATUS_CANNOT_FLIP",
    "STATUS_FLIPPED",
    "STATUS_MEANINGS",
    "STATUS_NO_FLIP",
    "STATUS_PENDING",
    "status_codes",
]

STATUS_PENDING = 0
STATUS_FLIPPED = 1
STATUS_NO_FLIP = 2
STATUS_CANNOT_FLIP = 3
STATUS_MEANINGS = {"0": "pending", "1": "flipped", "2": "no flip by t_max", "3": "cannot flip"}
STATUS_CODES = {int(code) for code in STATUS_MEANINGS}
# Scratch for later metrics of the same tile (never stored): each cell's integrator state at
# the start of its last accepted step (kernels.STATE_FIELDS; NaN where nothing was integrated).
LAST_STATES = "_last_states"


def status_codes(
    flip_time: npt.NDArray[np.float64], island: npt.NDArray[np.bool_]
) -> npt.NDArray[np.uint8]:
    """Per-cell status from flip times (s, inf = none) and the energy island mask.

    Raises ValueError on NaN: in the store NaN means "not computed", so it has no status.
    """
    nan = np.isnan(flip_time)
    if nan.any():
        raise ValueError(
            f"the kernel returned NaN for {int(nan.sum())} of {nan.size} cells "
            "(NaN means 'not computed' in the store)"
        )
    status = np.where(np.isfinite(flip_time), STATUS_FLIPPED, STATUS_NO_FLIP).astype(np.uint8)
    status[island] = STATUS_CANNOT_FLIP
    return status


def _island(job: Job, theta1: Cells, theta2: Cells) -> npt.NDArray[np.bool_]:
    return kernels.never_flips(theta1, theta2, **job.island_kwargs())


def _compute(job: Job, theta1: Cells, theta2: Cells) -> Mapping[str, npt.NDArray]:
    # The kernel fills the states whether or not it hands them back: the flip times are the
    # same bits either way (tests/test_metrics.py), and the certainty layer reads the states.
    flip_time, states = kernels.flip_times(theta1, theta2, **job.kernel_kwargs(), with_states=True)
    status = status_codes(flip_time, _island(job, theta1, theta2))
    return {"flip_time": flip_time, "status": status, LAST_STATES: states}


def _check(job: Job, theta1: Cells, theta2: Cells, values: Mapping[str, npt.NDArray]) -> list[str]:
    # Cell by cell, what a finished tile must satisfy: a status code for every cell, a finite
    # flip time in [0, t_max] exactly where it flipped, inf exactly where it did not, and the
    # island exactly where the energy says.
    # In the stored precision: a flip just before t_max may round up to float32(t_max).
    flip_time = np.asarray(values["flip_time"]).ravel()
    t_max = flip_time.dtype.type(job.flip.t_max)
    status = np.asarray(values[DONE_ARRAY]).ravel()
    missing = np.isnan(flip_time)
    rules = {
        "cells without a status code": ~np.isin(status, list(STATUS_CODES)),
        "finished cells holding no data (NaN: a lost chunk?)": missing,
        "flipped cells without a flip time in [0, t_max]": (status == STATUS_FLIPPED)
        & ~missing
        & ~((flip_time >= 0) & (flip_time <= t_max)),
        "cells marked 'no flip' whose flip time is not inf": np.isin(
            status, (STATUS_NO_FLIP, STATUS_CANNOT_FLIP)
        )
        & ~missing
        & ~np.isposinf(flip_time),
        "island cells not marked 'cannot flip', or marked outside the island": (
            status == STATUS_CANNOT_FLIP
        )
        != _island(job, theta1, theta2),
    }
    return [f"{int(bad.sum())} {what}" for what, bad in rules.items() if bad.any()]


FLIP_TIME = Metric(
    name="flip_time",
    arrays=(
        ArraySpec("flip_time", "float32", np.float32(np.nan), "first flip time", "s"),
        ArraySpec(
            DONE_ARRAY, "uint8", 0, "0 pending, 1 flipped, 2 no flip by t_max, 3 cannot flip"
        ),
    ),
    compute=_compute,
    skip=_island,
    check=_check,
)
