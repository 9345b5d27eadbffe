"""A `dask worker --preload`: this worker overruns its memory limit once, as a tile task starts.

When the first task is about to execute, it allocates (and touches) `DPFRACTAL_OVERRUN_BYTES`
and holds it, so that the worker's nanny finds the process above its terminate threshold and
ends it, as it ends a worker whose task really used too much memory; the marker file named by
`DPFRACTAL_OVERRUN_MARKER` makes the restarted worker behave. tests/test_cluster_faults.py.
"""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np
from distributed import WorkerPlugin


class Overrun(WorkerPlugin):
    def __init__(self, marker: str, nbytes: int) -> None:
        self.marker, self.nbytes = marker, nbytes
        self._hog: np.ndarray | None = None

    def transition(self, key: Any, start: str, finish: str, **kwargs: Any) -> None:
        if finish != "executing" or os.path.exists(self.marker):
            return
        open(self.marker, "w").close()  # noqa: SIM115 - an empty marker, closed at once
        self._hog = np.ones(self.nbytes // 8)  # every page written: resident, not reserved
        time.sleep(60)  # the nanny ends the process long before this


async def dask_setup(worker: Any) -> None:
    marker = os.environ["DPFRACTAL_OVERRUN_MARKER"]
    await worker.plugin_add(Overrun(marker, int(os.environ["DPFRACTAL_OVERRUN_BYTES"])))
