"""The certainty metric: per cell, bit flags saying why its flip time is not to be trusted.

Two more integrations per cell, each stopping at the flip like the main one: from the start
moved by epsilon along (1, 1)/sqrt 2, and from the start at tolerances `loose_factor` times
looser. A cell whose verdict or flip time (beyond `time_tolerance`) changes under either is
flagged; so is one whose main integration ends with an energy error over `energy_bound` (read
from the flip-time metric's last states, no integration). 0 means none of these. Island cells
cost nothing (the kernel skips them) unless the moved start leaves the island, which is then
integrated like any other.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from pipeline.config import Job
from pipeline.metrics.base import ArraySpec, Cells, Metric
from pipeline.metrics.flip_time import LAST_STATES

if TYPE_CHECKING:
    from kernels.dynamics import Pendulum

__all__ = [
    "CERTAINTY",
    "FLAG_ENERGY",
    "FLAG_INTEGRATION",
    "FLAG_MEANINGS",
    "FLAG_START",
    "CERTAINTY_PENDING",
    "changed",
    "energy_error",
    "shifted_starts",
]

FLAG_START = 1  # start-sensitive: the start moved by epsilon changes the verdict or the time
FLAG_INTEGRATION = 2  # integration-limited: a looser tolerance changes the verdict or the time
FLAG_ENERGY = 4  # the energy error at the last step exceeds the bound
FLAG_MEANINGS = {
    "0": "trustworthy",
    "1": "start-sensitive",
    "2": "integration-limited",
    "4": "energy error over the bound",
}
# The fill value: a cell not computed yet (no combination of flags reaches it).
CERTAINTY_PENDING = 255


def shifted_starts(theta1: Cells, theta2: Cells, epsilon: float) -> tuple[Cells, Cells]:
    """The starts moved by epsilon (rad) along +-(1, 1)/sqrt 2.

    The sign is that of theta1 + theta2 (of theta1 - theta2 on the anti-diagonal, + at the
    origin), so the mirror start (-theta1, -theta2) is moved to exactly the mirror point: the
    layer keeps the map's mirror symmetry bit for bit, and a mirrored tile written from its
    partner equals a fresh computation of it (tests/test_certainty.py).
    """
    sign = np.sign(theta1 + theta2)
    sign = np.where(sign == 0, np.sign(theta1 - theta2), sign)
    sign = np.where(sign == 0, 1.0, sign)
    step = sign * (epsilon / math.sqrt(2))
    return theta1 + step, theta2 + step


def changed(
    reference: npt.NDArray[np.float64], other: npt.NDArray[np.float64], time_tolerance: float
) -> npt.NDArray[np.bool_]:
    """Where two flip-time arrays (s, inf = no flip) differ in verdict or by > time_tolerance."""
    flipped, other_flipped = np.isfinite(reference), np.isfinite(other)
    with np.errstate(invalid="ignore"):  # inf - inf where neither flipped: masked below
        far = np.abs(reference - other) > time_tolerance
    return (flipped != other_flipped) | (flipped & other_flipped & far)


def energy_error(
    theta1: Cells, theta2: Cells, states: npt.NDArray[np.float64], physics: Pendulum
) -> npt.NDArray[np.float64]:
    """|H(state) - H(start)| / Q per cell: states as kernels/state.py's rows, starts at rest.

    Q = g m2 a2 (J) is the second arm's energy scale (m g l for point masses); NaN where the
    kernel integrated nothing (the island, starts over the top).
    """
    import kernels

    column = {name: states[:, k] for k, name in enumerate(kernels.STATE_FIELDS)}
    now = kernels.energy(
        column["theta1"], column["theta2"], column["omega1"], column["omega2"], physics
    )
    start = kernels.energy(theta1, theta2, 0.0, 0.0, physics)
    return np.abs(now - start) / physics.coefficients()[4]


def _compute(
    job: Job, theta1: Cells, theta2: Cells, given: Mapping[str, npt.NDArray]
) -> Mapping[str, npt.NDArray]:
    import kernels

    settings = job.certainty
    kwargs = job.kernel_kwargs()
    flip_time = np.asarray(given["flip_time"], dtype=np.float64)
    moved = kernels.flip_times(*shifted_starts(theta1, theta2, settings.epsilon), **kwargs)
    loose = {key: kwargs[key] * settings.loose_factor for key in ("rtol", "atol")}
    looser = kernels.flip_times(theta1, theta2, **(kwargs | loose))
    flags = np.where(changed(flip_time, moved, settings.time_tolerance), FLAG_START, 0)
    flags |= np.where(changed(flip_time, looser, settings.time_tolerance), FLAG_INTEGRATION, 0)
    error = energy_error(theta1, theta2, given[LAST_STATES], job.physics.pendulum())
    with np.errstate(invalid="ignore"):  # NaN (nothing integrated) is no error
        flags |= np.where(error > settings.energy_bound, FLAG_ENERGY, 0)
    return {"certainty": flags.astype(np.uint8)}


def _skip(job: Job, theta1: Cells, theta2: Cells) -> npt.NDArray[np.bool_]:
    # No integration where the start and the moved start both lie in the island.
    import kernels

    moved = shifted_starts(theta1, theta2, job.certainty.epsilon)
    island = kernels.never_flips(theta1, theta2, **job.island_kwargs())
    return island & kernels.never_flips(*moved, **job.island_kwargs())


def _check(job: Job, theta1: Cells, theta2: Cells, values: Mapping[str, npt.NDArray]) -> list[str]:
    flags = np.asarray(values["certainty"]).ravel()
    known = FLAG_START | FLAG_INTEGRATION | FLAG_ENERGY
    rules = {
        "finished cells without certainty flags (a lost chunk?)": flags == CERTAINTY_PENDING,
        "cells with unknown certainty flags": (flags != CERTAINTY_PENDING) & (flags > known),
    }
    return [f"{int(bad.sum())} {what}" for what, bad in rules.items() if bad.any()]


CERTAINTY = Metric(
    name="certainty",
    arrays=(
        ArraySpec(
            "certainty",
            "uint8",
            CERTAINTY_PENDING,
            "why the flip time is not to be trusted: bit flags, 0 trustworthy, 255 not computed",
            flags=tuple((int(bit), what) for bit, what in FLAG_MEANINGS.items() if bit != "0"),
        ),
    ),
    compute=_compute,
    uses=("flip_time", LAST_STATES),
    skip=_skip,
    check=_check,
    kernels=("flip_times",),
)
