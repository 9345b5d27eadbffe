"""The metric seam: a frozen description of per-cell arrays and how a tile computes them."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from pipeline.config import Job

__all__ = ["DONE_ARRAY", "ArraySpec", "Metric", "skip_mask", "write_order"]

Cells = npt.NDArray[np.float64]

# The array that marks cells done (non-zero once computed): a tile counts as done when all its
# cells are, so it is written last. Exactly one metric of a job holds it.
DONE_ARRAY = "status"


@dataclass(frozen=True)
class ArraySpec:
    """One per-cell zarr array: its name, dtype, fill value (= not computed) and attributes.

    `fields` names the values of a cell that holds several (a trailing axis, written in one
    chunk per tile); `mirror_sign` says, per field, how a value changes under the point mirror
    (th1, th2) -> (-th1, -th2): -1 for an angle or a rate of the state, 1 (the default, also
    when empty) for what the mirror keeps.
    """

    name: str
    dtype: str
    fill_value: float | int
    long_name: str
    units: str | None = None
    fields: tuple[str, ...] = ()
    mirror_sign: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        if self.mirror_sign and len(self.mirror_sign) != max(1, len(self.fields)):
            raise ValueError(f"{self.name}: one mirror sign per field")

    @property
    def cell_shape(self) -> tuple[int, ...]:
        """The shape of one cell's values: () for one value, (len(fields),) for several."""
        return (len(self.fields),) if self.fields else ()

    def attributes(self) -> dict[str, str | list[str]]:
        """The array's zarr attributes."""
        return (
            {"long_name": self.long_name}
            | ({"units": self.units} if self.units else {})
            | ({"fields": list(self.fields)} if self.fields else {})
        )


@dataclass(frozen=True)
class Metric:
    """What a cell stores for one quantity, and how a tile computes it.

    `arrays` are written in this order; a metric holding DONE_ARRAY has it last.
    `compute(job, theta1, theta2)` takes flat cell centres (rad) and returns one flat array per
    name. `skip(job, theta1, theta2)` is True where a cell needs no integration (the cost
    estimate that orders tasks); None when every cell costs the same. `check(job, theta1,
    theta2, values)` lists what contradicts itself in a finished tile's stored values (for
    `dpfractal verify`); None when the arrays carry no rule to check.
    """

    name: str
    arrays: tuple[ArraySpec, ...]
    compute: Callable[[Job, Cells, Cells], Mapping[str, npt.NDArray]]
    skip: Callable[[Job, Cells, Cells], npt.NDArray[np.bool_]] | None = None
    check: Callable[[Job, Cells, Cells, Mapping[str, npt.NDArray]], list[str]] | None = None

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
