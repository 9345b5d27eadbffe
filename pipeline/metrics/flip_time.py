"""The flip-time metric: the first flip time of each cell, its status code and its horizon.

Beside them it keeps, for each cell still swinging at t_max, the integrator's state at its last
step (`continuation/...`, NaN elsewhere), from which `dpfractal extend` goes on to a later t_max
exactly, and the horizon (s) each cell's values hold to, which an extension moves up tile by
tile.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import numpy.typing as npt

from kernels.state import MIRROR_SIGN, STATE_FIELDS, UNITS
from pipeline.config import Job
from pipeline.metrics.base import DONE_ARRAY, ArraySpec, Cells, Metric

__all__ = [
    "CONTINUATION",
    "FLIP_TIME",
    "HORIZON",
    "LAST_STATES",
    "STATUS_CANNOT_FLIP",
    "STATUS_FLIPPED",
    "STATUS_MEANINGS",
    "STATUS_NO_FLIP",
    "STATUS_PENDING",
    "continuation_values",
    "status_codes",
]

STATUS_PENDING = 0
STATUS_FLIPPED = 1
STATUS_NO_FLIP = 2
STATUS_CANNOT_FLIP = 3
STATUS_MEANINGS = {"0": "pending", "1": "flipped", "2": "no flip by t_max", "3": "cannot flip"}
STATUS_CODES = {int(code) for code in STATUS_MEANINGS}
# Scratch for later metrics of the same tile (never stored): each cell's integrator state at
# the start of its last accepted step (kernels/state.py; NaN where nothing was integrated).
LAST_STATES = "_last_states"

HORIZON = "horizon"
# The saved integrator state of cells still swinging, all fields of a tile in one chunk (written
# at once: never half old, half new), in a group of its own (xarray.open_zarr of the store shows
# the map, not this).
CONTINUATION = "continuation/state"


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
    import kernels  # here, not at import: reading a store's layout needs no compiler

    return kernels.never_flips(theta1, theta2, **job.island_kwargs())


def _compute(job: Job, theta1: Cells, theta2: Cells) -> Mapping[str, npt.NDArray]:
    import kernels

    flip_time, states = kernels.flip_times(theta1, theta2, **job.kernel_kwargs(), with_states=True)
    status = status_codes(flip_time, _island(job, theta1, theta2))
    return (
        {"flip_time": flip_time}
        | continuation_values(states, status)
        | {HORIZON: np.full(flip_time.shape, job.flip.t_max), DONE_ARRAY: status}
        | {LAST_STATES: states}  # every integrated cell's, for the certainty layer (scratch)
    )


def continuation_values(
    states: npt.NDArray[np.float64], status: npt.NDArray[np.uint8]
) -> dict[str, npt.NDArray[np.float64]]:
    """The continuation array of cells: their states (n, 12) where still swinging, else NaN."""
    return {CONTINUATION: np.where((status == STATUS_NO_FLIP)[:, None], states, np.nan)}


def _check(job: Job, theta1: Cells, theta2: Cells, values: Mapping[str, npt.NDArray]) -> list[str]:
    # Cell by cell, what a finished tile must satisfy: a status code for every cell, a finite
    # flip time in [0, t_max] exactly where it flipped, inf exactly where it did not, the
    # island exactly where the energy says, the job's horizon, and a state to go on from
    # exactly where the pendulum still swings.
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
    if HORIZON in values:  # stores before format 3 have neither the horizon nor the states
        still = status == STATUS_NO_FLIP
        states = _states(values)
        rules[f"cells whose horizon is not t_max = {job.flip.t_max} s"] = (
            np.asarray(values[HORIZON]).ravel() != job.flip.t_max
        )
        rules["cells still swinging without the state to go on from, or others with one"] = (
            np.isfinite(states).all(axis=1) != still
        ) | (np.isnan(states).all(axis=1) == still)
    return [f"{int(bad.sum())} {what}" for what, bad in rules.items() if bad.any()]


def _states(values: Mapping[str, npt.NDArray]) -> npt.NDArray[np.float64]:
    return np.asarray(values[CONTINUATION]).reshape(-1, len(STATE_FIELDS))


FLIP_TIME = Metric(
    name="flip_time",
    arrays=(
        ArraySpec("flip_time", "float32", np.float32(np.nan), "first flip time", "s"),
        ArraySpec(
            CONTINUATION,
            "float64",
            np.nan,
            "integrator state at the start of the last step (cells still swinging at t_max); "
            + UNITS,
            fields=STATE_FIELDS,
            # Time, step and cosines stay under the mirror; sines, rates, accelerations and
            # passages over the top flip.
            mirror_sign=MIRROR_SIGN,
        ),
        ArraySpec(HORIZON, "float64", np.nan, "t_max this cell's values hold to", "s"),
        ArraySpec(
            DONE_ARRAY, "uint8", 0, "0 pending, 1 flipped, 2 no flip by t_max, 3 cannot flip"
        ),
    ),
    compute=_compute,
    skip=_island,
    check=_check,
    kernels=("flip_times",),
)
