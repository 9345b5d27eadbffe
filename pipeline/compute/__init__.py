"""Computing a job: tile tasks (worker side), the scheduler that plans and runs them, scattered
samples for the boundary's dimension (sampling), and the
one place a dask client or LocalCluster is made. Imports no rich, typer, xarray, datashader or
matplotlib, so workers stay light.
"""

from typing import Any

# Where each public name lives. A name is imported on first use (PEP 562, as in kernels/), so a
# job loads neither the verification nor the sampling code it does not call.
_HOMES = {
    "ClusterUnreachable": "cluster",
    "cluster_client": "cluster",
    "dashboard_link": "cluster",
    "local_cluster": "cluster",
    "tasks_on_scheduler": "cluster",
    "ExtensionRefused": "extension",
    "check_extension": "extension",
    "SampleBatch": "sampling",
    "SampleResult": "sampling",
    "compute_batch": "sampling",
    "uncertain_starts": "sampling",
    "ProgressReporter": "scheduler",
    "RunSummary": "scheduler",
    "extend_job": "scheduler",
    "plan_job": "scheduler",
    "run_job": "scheduler",
    "run_tasks": "scheduler",
    "submit_job": "scheduler",
    "TaskFailed": "tasks",
    "TaskStats": "tasks",
    "compute_task": "tasks",
    "TileCheck": "verification",
    "VerifyReport": "verification",
    "check_tile": "verification",
    "mark_pending": "verification",
    "record_verification": "verification",
    "repair_tiles": "verification",
    "verify_job": "verification",
}


def __getattr__(name: str) -> Any:
    if name not in _HOMES:  # a submodule (`pipeline.compute.cluster`), loaded on first use too
        try:
            return __import__(f"{__name__}.{name}", fromlist=["__name__"])
        except ModuleNotFoundError as missing:
            if missing.name != f"{__name__}.{name}":
                raise
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    home = __import__(f"{__name__}.{_HOMES[name]}", fromlist=[name])
    value = getattr(home, name)
    globals()[name] = value
    return value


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
