"""Which metrics a job's store holds."""

from __future__ import annotations

from pipeline.config import Job
from pipeline.metrics.base import Metric
from pipeline.metrics.flip_time import FLIP_TIME

__all__ = ["job_metrics"]


def job_metrics(job: Job) -> tuple[Metric, ...]:
    """The metrics of a job's store, in order (today every job stores flip time and status)."""
    del job  # the job chooses among them once there is more than one
    return (FLIP_TIME,)
