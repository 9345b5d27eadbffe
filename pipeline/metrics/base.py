"""The metric seam: a frozen description of per-cell arrays and how a tile computes them."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from pipeline.config import Job

__all__ = [
    "DONE_ARRAY",
    "SCRATCH",
    "ArraySpec",
    "Metric",
    "compute_metric",
    "compute_order",
    "skip_mask",
    "write_order",
]

Cells = npt.NDArray[np.float64]

# The array that marks cells done (non-zero once computed): a tile counts as done when all its
# cells are, so it is written last. Exactly one metric of a job holds it.
DONE_ARRAY = "status"
# Computed values whose names start with this are passed to later metrics, never stored.
SCRATCH = "_"


@dataclass(frozen=True)
class ArraySpec:
    """One per-cell zarr array: its name, dtype, fill value (= not computed) and attributes.

    `fields` names the values of a cell that holds several (a trailing axis, written in one
    chunk per tile); `mirror_sign` says, per field, how a value changes under the point mirror
    (th1, th2) -> (-th1, -th2): -1 for an angle or a rate of the state, 1 (the default, also
    when empty) for what the mirror keeps.
    `flags`, for an array of bit flags, pairs each bit with its meaning ((1, "start-sensitive"),
    ...); they become CF's `flag_masks` and `flag_meanings` attributes.
    """

    name: str
    dtype: str
    fill_value: float | int
    long_name: str
    units: str | None = None
    fields: tuple[str, ...] = ()
    mirror_sign: tuple[int, ...] = ()
    flags: tuple[tuple[int, str], ...] = ()

    def __post_init__(self) -> None:
        if self.mirror_sign and len(self.mirror_sign) != max(1, len(self.fields)):
            raise ValueError(f"{self.name}: one mirror sign per field")

    @property
    def cell_shape(self) -> tuple[int, ...]:
        """The shape of one cell's values: () for one value, (len(fields),) for several."""
        return (len(self.fields),) if self.fields else ()

    def attributes(self) -> dict[str, Any]:
        """The array's zarr attributes."""
        attributes: dict[str, Any] = {"long_name": self.long_name}
        if self.units:
            attributes["units"] = self.units
        if self.fields:
            attributes["fields"] = list(self.fields)
        if self.flags:
            attributes["flag_masks"] = [bit for bit, _ in self.flags]
            attributes["flag_meanings"] = " ".join(what.replace(" ", "_") for _, what in self.flags)
        return attributes


@dataclass(frozen=True)
class Metric:
    """What a cell stores for one quantity, and how a tile computes it.

    `arrays` are written in this order; a metric holding DONE_ARRAY has it last.
    `compute(job, theta1, theta2)` takes flat cell centres (rad) and returns one flat array per
    name. `skip(job, theta1, theta2)` is True where a cell needs no integration (the cost
    estimate that orders tasks); None when every cell costs the same. `check(job, theta1,
    theta2, values)` lists what contradicts itself in a finished tile's stored values (for
    `dpfractal verify`); None when the arrays carry no rule to check. A metric that reads other
    metrics' arrays of the same tile names them in `uses`; it is computed after them and called
    as `compute(job, theta1, theta2, {name: values})`. A computed name starting with
    SCRATCH ("_") is for such later metrics only: never reshaped, stored or checked.
    `kernels` names the compiled kernels `compute` calls (kernels.entry_points.KERNELS), so
    that a run can compile them once per machine before its first tile
    (pipeline/compute/warmup.py).
    """

    name: str
    arrays: tuple[ArraySpec, ...]
    compute: Callable[..., Mapping[str, npt.NDArray]]
    skip: Callable[[Job, Cells, Cells], npt.NDArray[np.bool_]] | None = None
    check: Callable[[Job, Cells, Cells, Mapping[str, npt.NDArray]], list[str]] | None = None
    uses: tuple[str, ...] = ()
    kernels: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        names = [spec.name for spec in self.arrays]
        if len(set(names)) != len(names):
            raise ValueError(f"metric {self.name}: array names repeat ({names})")
        if DONE_ARRAY in names and names[-1] != DONE_ARRAY:
            raise ValueError(f"metric {self.name}: {DONE_ARRAY} must be the last array written")

    @property
    def marks_done(self) -> bool:
        """Whether this metric writes the array that marks cells done."""
        return any(spec.name == DONE_ARRAY for spec in self.arrays)


def compute_order(metrics: Sequence[Metric]) -> list[Metric]:
    """The metrics in the order a tile computes them: those that read others' arrays last."""
    return sorted(metrics, key=lambda metric: bool(metric.uses))


def compute_metric(
    metric: Metric, job: Job, theta1: Cells, theta2: Cells, values: Mapping[str, npt.NDArray]
) -> Mapping[str, npt.NDArray]:
    """One metric's arrays over flat cells, given the arrays computed before it (`uses`)."""
    if not metric.uses:
        return metric.compute(job, theta1, theta2)
    return metric.compute(job, theta1, theta2, {name: values[name] for name in metric.uses})


def write_order(metrics: Sequence[Metric]) -> tuple[ArraySpec, ...]:
    """All arrays of the metrics in the order a tile writes them: the done array last.

    Exactly one metric must mark tiles done; the others' arrays come first, so a tile whose
    done array is complete has every other array in place.
    """
    marking = [metric for metric in metrics if metric.marks_done]
    if len(marking) != 1:
        raise ValueError(f"exactly one metric must mark tiles done, got {len(marking)}")
    rest = [spec for metric in metrics if metric is not marking[0] for spec in metric.arrays]
    return (*rest, *marking[0].arrays)


def skip_mask(
    job: Job, metrics: Sequence[Metric]
) -> Callable[[Cells, Cells], npt.NDArray[np.bool_]] | None:
    """Where no metric of the job needs work (for cost estimates); None if every cell does."""
    if not metrics or any(metric.skip is None for metric in metrics):
        return None

    def skip(theta1: Cells, theta2: Cells) -> npt.NDArray[np.bool_]:
        mask = np.ones(np.shape(theta1), dtype=bool)
        for metric in metrics:
            mask &= metric.skip(job, theta1, theta2)  # type: ignore[misc]
        return mask

    return skip
