"""A sweep's maps as the standalone jobs they equal: the one place a sweep becomes maps."""

from __future__ import annotations

from pipeline.config import Job, Physics
from pipeline.sweep_settings import sweep_points

__all__ = ["map_jobs", "map_label"]


def map_jobs(job: Job) -> list[tuple[tuple[int, ...], Job]]:
    """Each map of a sweep, with its index along the store's leading dimensions, as the job
    without a sweep whose store it equals byte for byte; a job without a sweep is its own map.
    """
    if job.sweep is None:
        return [((), job)]
    maps = []
    for index, values in sweep_points(job.sweep):
        swept = {key.removeprefix("physics."): value for key, value in values.items()}
        physics = Physics.model_validate(job.physics.model_dump() | swept)
        maps.append((index, job.model_copy(update={"physics": physics, "sweep": None})))
    return maps


def map_label(job: Job, index: tuple[int, ...]) -> str:
    """`mass2=2, length2=0.5`: a map of a sweep by its parameters' values."""
    assert job.sweep is not None
    return ", ".join(
        f"{key.rpartition('.')[2]}={values[i]:g}"
        for (key, values), i in zip(job.sweep.items(), index, strict=True)
    )
