"""The job's sweep: section: one or two physical parameters, each over a list of values.

A sweep maps every combination of its values to one map over the job's (theta1, theta2) grid;
its parameters become the store's leading dimensions, in the order the job gives them. Values
come from a list or from `{from, to, count, spacing: linear | log}`; generated values are
rounded to 12 significant digits, so `{from: 0.5, to: 2, count: 4, spacing: log}` gives exactly
the numbers a reader types into `.sel(mass2=...)`.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictInt

__all__ = [
    "MAX_MAPS",
    "SWEEPABLE",
    "SweepAxes",
    "SweepRange",
    "check_sweep",
    "parse_sweep",
    "sweep_dims",
    "sweep_points",
    "sweep_shape",
    "sweep_spec",
    "swept_physics",
]

# Parameters a sweep may vary: those of the physics that are positive numbers. The flip rule's
# t_max is not among them: `dpfractal extend` takes a finished map to a longer horizon.
SWEEPABLE = ("physics.g", "physics.length", "physics.length2", "physics.mass", "physics.mass2")
# More maps than this is a mistake in the range (count: 10000), not a study: each map is a
# whole map of the grid, stored.
MAX_MAPS = 1024
# One or two leading dimensions: a 1-d sweep is a strip of maps, a 2-d one a grid of them.
MAX_DIMS = 2

# The parameter ("physics.mass2") -> its values, in the job's order.
SweepAxes = dict[str, tuple[float, ...]]


class SweepRange(BaseModel):
    """`count` values from `from` to `to` (both included), evenly spaced or in a ratio."""

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    start: float = Field(alias="from", allow_inf_nan=False, strict=True)
    stop: float = Field(alias="to", allow_inf_nan=False, strict=True)
    count: StrictInt = Field(ge=1, le=MAX_MAPS)
    spacing: Literal["linear", "log"] = "linear"

    def values(self) -> tuple[float, ...]:
        if self.count == 1:
            return (self.start,)
        if self.spacing == "log":
            if self.start <= 0 or self.stop <= 0:
                raise ValueError("spacing: log needs from and to above 0")
            low, high = math.log(self.start), math.log(self.stop)
            raw = [math.exp(low + i * (high - low) / (self.count - 1)) for i in range(self.count)]
        else:
            step = (self.stop - self.start) / (self.count - 1)
            raw = [self.start + i * step for i in range(self.count)]
        raw[0], raw[-1] = self.start, self.stop  # the ends as given, to the last bit
        return tuple(float(f"{value:.12g}") for value in raw)


def _axis_values(value: Any) -> tuple[float, ...]:
    if isinstance(value, Mapping):
        return SweepRange.model_validate(dict(value)).values()
    if not isinstance(value, list | tuple):
        raise ValueError("must be a list of values or {from, to, count, spacing}")
    if not value:
        raise ValueError("is an empty list: give at least one value")
    for item in value:
        if isinstance(item, bool) or not isinstance(item, int | float):
            raise ValueError(f"must hold numbers, got {item!r}")
    return tuple(float(item) for item in value)


def parse_sweep(value: Any) -> SweepAxes | None:
    """The sweep: section as parameter -> values (a ValueError names what is wrong)."""
    if value is None:
        return None
    if not isinstance(value, Mapping) or not value:
        raise ValueError(
            "must map one or two parameters to their values, e.g. physics.mass2: [0.5, 1, 2]"
        )
    axes: SweepAxes = {}
    for key, axis in value.items():
        if key not in SWEEPABLE:
            hint = (
                "; a longer t_max is `dpfractal extend`'s"
                if key == "flip.t_max"
                else f"; sweepable: {', '.join(SWEEPABLE)}"
            )
            raise ValueError(f"{key!r} is not a parameter a sweep can vary{hint}")
        try:
            axes[key] = _axis_values(axis)
        except ValueError as exc:
            message = str(exc).splitlines()[-1] if "validation error" in str(exc) else str(exc)
            raise ValueError(f"{key}: {message.strip()}") from None
    return check_sweep(axes)


def check_sweep(axes: SweepAxes) -> SweepAxes:
    """The axes, or ValueError: at most two, physical values, none twice, not too many maps."""
    if len(axes) > MAX_DIMS:
        raise ValueError(f"varies {len(axes)} parameters; a sweep varies one or two")
    for key, values in axes.items():
        bad = [value for value in values if not (math.isfinite(value) and value > 0)]
        if bad:
            raise ValueError(f"{key}: {bad[0]!r} is not physical (must be a number above 0)")
        repeated = sorted({value for value in values if values.count(value) > 1})
        if repeated:
            raise ValueError(f"{key}: repeats {repeated[0]!r}; each value once")
    if math.prod(len(values) for values in axes.values()) > MAX_MAPS:
        raise ValueError(
            f"makes {math.prod(len(v) for v in axes.values())} maps; a sweep holds at most "
            f"{MAX_MAPS}"
        )
    return axes


def sweep_dims(axes: SweepAxes) -> tuple[str, ...]:
    """The store's leading dimensions: the parameters' names (`mass2`, `g`), in job order."""
    return tuple(key.rpartition(".")[2] for key in axes)


def sweep_shape(axes: SweepAxes) -> tuple[int, ...]:
    """Maps along each leading dimension."""
    return tuple(len(values) for values in axes.values())


def sweep_points(axes: SweepAxes) -> list[tuple[tuple[int, ...], dict[str, float]]]:
    """Every map: (its index along the leading dimensions, parameter -> value), row-major."""
    keys = list(axes)
    ranges = [range(len(axes[key])) for key in keys]
    return [
        (index, {key: axes[key][i] for key, i in zip(keys, index, strict=True)})
        for index in itertools.product(*ranges)
    ]


def swept_physics(axes: SweepAxes | None) -> list[str]:
    """The physics fields a sweep sets (`mass2`): the sweep's values replace physics' own."""
    return [key.removeprefix("physics.") for key in axes or {}]


def sweep_spec(axes: SweepAxes | None) -> dict[str, Any]:
    """The sweep's part of a job's result spec (none without a sweep)."""
    # A list, not a mapping: the hash's JSON sorts keys, and the order of the parameters is the
    # order of the store's leading dimensions.
    if axes is None:
        return {}
    return {"sweep": [[key, list(values)] for key, values in axes.items()]}
