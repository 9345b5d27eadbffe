"""The job's `cluster:` section: where it runs. An execution setting, never part of the result.

Kept beside `config` (which holds it as `Job.cluster`); `compute.cluster` turns it into a dask
client, `compute.cluster.choose_cluster` decides what `workers: auto` means for a job.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, model_validator

__all__ = ["AUTO", "Cluster"]

AUTO = "auto"


def _workers(value: Any) -> Any:
    # One message for both forms, rather than pydantic's one per member of the union
    # (tests/bad_configs/negative_workers.yaml, workers_not_auto.yaml).
    if value is None or value == AUTO:
        return value
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"expected auto or a number of worker processes >= 0, got {value!r}")
    return value


class Cluster(BaseModel):
    """Where the job runs: a LocalCluster of `workers` processes (0: in the driver's own
    process, without dask; `auto`: in the driver's process when the job is small enough, else
    one worker per CPU), a running `scheduler` at an address, or the one a `scheduler_file`
    names (dask-jobqueue, dask-mpi, `dask scheduler --scheduler-file`).

    `auto` sizes a job by its cells outside the energy island times t_max (cell-seconds, see
    `compute.cluster.IN_PROCESS_WORK`): a LocalCluster costs seconds to start and its workers
    seconds to load the kernels, more than a small job's whole computation.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    workers: Annotated[int | Literal["auto"] | None, BeforeValidator(_workers)] = None
    scheduler: Annotated[str, Field(min_length=1)] | None = None
    scheduler_file: Path | None = None

    @model_validator(mode="after")
    def _one_of(self) -> Cluster:
        given = [
            name
            for name in ("workers", "scheduler", "scheduler_file")
            if getattr(self, name) is not None
        ]
        if len(given) > 1:
            raise ValueError(
                f"give one of workers, scheduler or scheduler_file, not {' and '.join(given)}"
            )
        return self

    @property
    def is_local(self) -> bool:
        """No scheduler given: a LocalCluster, this process, or `auto`'s choice of the two."""
        return self.scheduler is None and self.scheduler_file is None
