"""What a job may ask its cells to store: the metric names, and the settings of the metrics.

Kept apart from `pipeline.config` (which uses them in `Job`) so that the list of metrics and
their settings grow in one place; `pipeline/metrics/selection.py` maps each name to its Metric.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["DEFAULT_METRICS", "Certainty", "MetricName", "check_metrics"]

# The per-cell quantities a job can store (pipeline/metrics/selection.py has their Metrics).
MetricName = Literal["flip_time", "lyapunov", "megno", "flips", "certainty"]
DEFAULT_METRICS: tuple[str, ...] = ("flip_time",)


def check_metrics(names: tuple[str, ...]) -> tuple[str, ...]:
    """The names of a job's metrics, or ValueError: flip_time among them, none twice."""
    if "flip_time" not in names:
        raise ValueError("must include flip_time (its status array marks cells done)")
    if len(set(names)) != len(names):
        raise ValueError(f"names a metric twice: {list(names)}")
    return names


class Certainty(BaseModel):
    """Settings of the `certainty` metric: the start's shift `epsilon` (rad) along (1, 1)/sqrt 2,
    the factor by which the second integration's tolerances are looser, the flip-time
    difference (s) that counts as a change, and the energy error that flags a trajectory, in
    units of Q = g m2 a2 (m g l for the seed's point masses; docs/how-to/certainty.md).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    epsilon: Annotated[float, Field(gt=0, lt=0.1, allow_inf_nan=False, strict=True)] = 1e-6
    loose_factor: Annotated[float, Field(gt=1, le=1e6, allow_inf_nan=False, strict=True)] = 20.0
    time_tolerance: Annotated[float, Field(gt=0, allow_inf_nan=False, strict=True)] = 0.01
    energy_bound: Annotated[float, Field(gt=0, allow_inf_nan=False, strict=True)] = 1e-6

    def spec(self, metrics: tuple[str, ...]) -> dict[str, Any]:
        """{"certainty": these settings} for a result spec, or {} when the metric is not chosen."""
        return {"certainty": self.model_dump(mode="json")} if "certainty" in metrics else {}
