"""What one cell of the map stores: each `Metric` names its arrays and computes them.

A job's store holds the arrays of its metrics, one zarr array each, written per tile in
`write_order`; the last of them (`status`) marks the tile done. To add a per-cell quantity,
write a `Metric` beside `flip_time.py` and list it in `job_metrics`; `chaos.py` holds the
chaos indicators (lyapunov, megno, flips: one variational integration), `certainty.py` flags the
cells whose flip time a shifted start or a looser tolerance changes.
"""

from pipeline.metrics.base import (
    DONE_ARRAY,
    SCRATCH,
    ArraySpec,
    Metric,
    compute_metric,
    compute_order,
    skip_mask,
    write_order,
)
from pipeline.metrics.certainty import (
    CERTAINTY,
    CERTAINTY_PENDING,
    FLAG_ENERGY,
    FLAG_INTEGRATION,
    FLAG_MEANINGS,
    FLAG_START,
    shifted_starts,
)
from pipeline.metrics.chaos import FLIPS, LYAPUNOV, MEGNO, REGULAR_MEGNO, chaos_values
from pipeline.metrics.flip_time import (
    CONTINUATION,
    FLIP_TIME,
    HORIZON,
    LAST_STATES,
    STATUS_CANNOT_FLIP,
    STATUS_FLIPPED,
    STATUS_MEANINGS,
    STATUS_NO_FLIP,
    STATUS_PENDING,
    continuation_values,
    status_codes,
)
from pipeline.metrics.selection import job_metrics

__all__ = [
    "CERTAINTY",
    "CERTAINTY_PENDING",
    "CONTINUATION",
    "DONE_ARRAY",
    "FLAG_ENERGY",
    "FLAG_INTEGRATION",
    "FLAG_MEANINGS",
    "FLAG_START",
    "FLIPS",
    "FLIP_TIME",
    "HORIZON",
    "LAST_STATES",
    "LYAPUNOV",
    "MEGNO",
    "REGULAR_MEGNO",
    "SCRATCH",
    "STATUS_CANNOT_FLIP",
    "STATUS_FLIPPED",
    "STATUS_MEANINGS",
    "STATUS_NO_FLIP",
    "STATUS_PENDING",
    "ArraySpec",
    "Metric",
    "chaos_values",
    "compute_metric",
    "compute_order",
    "continuation_values",
    "job_metrics",
    "shifted_starts",
    "skip_mask",
    "status_codes",
    "write_order",
]
