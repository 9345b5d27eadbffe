"""A computing process reuses the memory a tile frees (pipeline/compute/memory.py)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

# Each round allocates, fills and frees a tile's saved states (186² × 12 float64, 3.3 MB), as a
# tile task does; the minor page faults over 20 rounds say whether the pages were mapped afresh
# each time.
ROUNDS = textwrap.dedent(
    """
    import resource, sys
    import numpy as np
    from pipeline.compute.memory import keep_freed_memory

    def faults():
        start = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        for _ in range(20):
            states = np.empty((186, 186, 12))
            states.fill(1.0)
            del states
        return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - start

    before = faults()
    assert keep_freed_memory()
    faults()  # the heap grows to hold the array once
    print(before, faults())
    """
)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_a_worker_started_as_dasks_nanny_starts_it_reuses_a_tiles_freed_arrays() -> None:
    env = {**os.environ, "MALLOC_TRIM_THRESHOLD_": "65536"}  # as the nanny sets it
    done = subprocess.run(
        [sys.executable, "-c", ROUNDS], env=env, capture_output=True, text=True, check=True
    )
    before, after = map(int, done.stdout.split())
    pages = 186 * 186 * 12 * 8 // 4096
    assert before >= 20 * pages * 0.9  # every round mapped its array afresh
    assert after < pages  # now none does
