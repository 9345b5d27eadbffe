"""Flip verdicts of scattered starts on the cluster: the samples behind `dpfractal dimension`.

The starts are drawn by the caller (`experiments.uncertainty_starts`); here they are cut into
batches, each batch one task that runs the job's own kernel settings on its starts and their
moved copies, and the verdicts come back as a (starts, eps) table of which start is uncertain.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

import kernels
from pipeline.compute.scheduler import ProgressReporter, collect
from pipeline.compute.tasks import TaskFailed
from pipeline.config import Job

if TYPE_CHECKING:  # distributed is imported where a cluster is used, not to be typed
    from distributed import Client

__all__ = ["SampleBatch", "SampleResult", "compute_batch", "uncertain_starts"]

# Starts per task: about a second of kernel time per eps on one core.
BATCH = 2000


@dataclass(frozen=True)
class SampleBatch:
    """Starts (rad) of one task, shape (n,), and their moved copies, shape (n, eps)."""

    index: int
    theta1: npt.NDArray[np.float64]
    theta2: npt.NDArray[np.float64]
    moved1: npt.NDArray[np.float64]
    moved2: npt.NDArray[np.float64]


@dataclass(frozen=True)
class SampleResult:
    """Which start of a batch changes verdict at each eps; `points` integrations asked for."""

    index: int
    uncertain: npt.NDArray[np.bool_]
    points: int


def compute_batch(batch: SampleBatch, job: Job) -> SampleResult:
    """Flip or no flip by t_max at each start and moved start (worker side)."""
    kwargs = job.kernel_kwargs()
    flips = np.isfinite(kernels.flip_times(batch.theta1, batch.theta2, **kwargs))
    moved = kernels.flip_times(batch.moved1.ravel(), batch.moved2.ravel(), **kwargs)
    moved_flips = np.isfinite(moved).reshape(batch.moved1.shape)
    return SampleResult(batch.index, moved_flips != flips[:, None], batch.moved1.size + flips.size)


def uncertain_starts(
    job: Job,
    starts: Sequence[npt.NDArray[np.float64]],
    client: Client | None = None,
    progress: ProgressReporter | None = None,
) -> npt.NDArray[np.bool_]:
    """The (starts, eps) table of eps-uncertain starts, computed here or on `client`.

    `starts` is (theta1, theta2, moved1, moved2) as `uncertainty_starts` returns them.
    """
    theta1, theta2, moved1, moved2 = starts
    batches = [
        SampleBatch(k, theta1[s], theta2[s], moved1[s], moved2[s])
        for k, s in enumerate(slice(i, i + BATCH) for i in range(0, theta1.size, BATCH))
    ]
    if progress is not None:
        progress.start(len(batches), theta1.size * (1 + moved1.shape[1]))
    if client is None:
        results = []
        for batch in batches:
            results.append(compute_batch(batch, job))
            if progress is not None:
                progress.advance(results[-1].points)
    else:
        futures = client.map(compute_batch, batches, job=job, pure=False)
        results = collect(client, futures, progress, TaskFailed, job)
    ordered = sorted(results, key=lambda result: result.index)
    return np.concatenate([result.uncertain for result in ordered], axis=0)
