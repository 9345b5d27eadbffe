"""Computing a job: tile tasks (worker side), the scheduler that plans and runs them, scattered
samples for the boundary's dimension (sampling), and the
one place a dask client or LocalCluster is made. Imports no rich, typer, xarray, datashader or
matplotlib, so workers stay light.
"""

from pipeline.compute.cluster import (
    ClusterUnreachable,
    cluster_client,
    dashboard_link,
    local_cluster,
    tasks_on_scheduler,
)
from pipeline.compute.extension import ExtensionRefused, check_extension
from pipeline.compute.sampling import SampleBatch, SampleResult, compute_batch, uncertain_starts
from pipeline.compute.scheduler import (
    ProgressReporter,
    RunSummary,
    extend_job,
    plan_job,
    run_job,
    run_tasks,
    submit_job,
)
from pipeline.compute.tasks import TaskFailed, TaskStats, compute_task
from pipeline.compute.verification import (
    TileCheck,
    VerifyReport,
    check_tile,
    mark_pending,
    record_verification,
    repair_tiles,
    verify_job,
)

__all__ = [
    "ClusterUnreachable",
    "ExtensionRefused",
    "ProgressReporter",
    "RunSummary",
    "SampleBatch",
    "SampleResult",
    "TaskFailed",
    "TaskStats",
    "TileCheck",
    "VerifyReport",
    "check_extension",
    "check_tile",
    "cluster_client",
    "compute_batch",
    "compute_task",
    "dashboard_link",
    "extend_job",
    "local_cluster",
    "mark_pending",
    "plan_job",
    "record_verification",
    "repair_tiles",
    "run_job",
    "run_tasks",
    "submit_job",
    "tasks_on_scheduler",
    "uncertain_starts",
    "verify_job",
]
