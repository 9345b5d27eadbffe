"""What one cell of the map stores: each `Metric` names its arrays and computes them.

A job's store holds the arrays of its metrics, one zarr array each, written per tile in
`write_order`; the last of them (`status`) marks the tile done. To add a per-cell quantity,
write a `Metric` beside `flip_time.py` and list it in `job_metrics`; `chaos.py` holds the
chaos indicators (lyapunov, megno, flips: one variational integration).
"""

from pipeline.metrics.base import (
    DONE_ARRAY,
    ArraySpec,
    Metric,
    skip_mask,
    write_order,
)
from pipeline.metrics.chaos import FLIPS, LYAPUNOV, MEGNO, REGULAR_MEGNO, chaos_values
from pipeline.metrics.flip_time import (
    CONTINUATION,
    FLIP_TIME,
    HORIZON,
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
    "CONTINUATION",
    "DONE_ARRAY",
    "FLIPS",
    "FLIP_TIME",
    "HORIZON",
    "LYAPUNOV",
    "MEGNO",
    "REGULAR_MEGNO",
    "STATUS_CANNOT_FLIP",
    "STATUS_FLIPPED",
    "STATUS_MEANINGS",
    "STATUS_NO_FLIP",
    "STATUS_PENDING",
    "ArraySpec",
    "Metric",
    "continuation_values",
    "chaos_values",
    "job_metrics",
    "skip_mask",
    "status_codes",
    "write_order",
]
