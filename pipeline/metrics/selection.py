"""Which metrics a job's store holds: the job's `metrics` names, looked up here."""

from __future__ import annotations

from pipeline.config import Job
from pipeline.metrics.base import Metric
from pipeline.metrics.certainty import CERTAINTY
from pipeline.metrics.chaos import CHAOS_INTEGRATION, FLIPS, LYAPUNOV, MEGNO, SCRATCH_VALUES
from pipeline.metrics.flip_time import FLIP_TIME

__all__ = ["job_metrics"]

# One entry per name of `pipeline.config.MetricName`; tests/test_metrics.py checks they match.
_BY_NAME: dict[str, Metric] = {
    "flip_time": FLIP_TIME,
    "lyapunov": LYAPUNOV,
    "megno": MEGNO,
    "flips": FLIPS,
    "certainty": CERTAINTY,
}


def job_metrics(job: Job) -> tuple[Metric, ...]:
    """The metrics of a job's store, in the job's order (`write_order` puts status last).

    A job with any chaos indicator also gets the one integration they share, first; it stores
    nothing (no arrays), so the store's layout is the job's metrics' alone.
    """
    named = tuple(_BY_NAME[name] for name in job.metrics)
    if any(set(metric.uses) & set(SCRATCH_VALUES) for metric in named):
        return (CHAOS_INTEGRATION, *named)
    return named
