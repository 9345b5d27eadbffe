"""The zoom command: compute a named window of a stored map afresh, finer, and render it."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Annotated

import typer

from pipeline.cli.options import CommandError, IslandOpt, OutOpt, SchemeOpt, StoreArg, ZoomNameArg
from pipeline.cli.pictures import write_renders
from pipeline.cli.progress import JobProgress, terminal
from pipeline.cli.reports import say_cluster_started, say_dashboard
from pipeline.cli.stores import colour_scale, default_out, open_store_map, reads_store
from pipeline.locations import location_name, sibling

if TYPE_CHECKING:  # imported where used, so that --help loads none of them
    from pipeline.compute import RunSummary
    from pipeline.config import Cluster, Job

__all__ = ["COMMANDS", "cluster_for", "zoom"]


@reads_store
def zoom(
    store: StoreArg,
    name: ZoomNameArg,
    resolution: Annotated[int, typer.Option(help="Cells along θ1 of the new map.")] = 512,
    workers: Annotated[
        int | None,
        typer.Option(
            min=0,
            help="Local worker processes; 0 computes here (default: the job's cluster, its "
            "scheduler included).",
        ),
    ] = None,
    scheme: SchemeOpt = "log",
    island: IslandOpt = False,
    out: OutOpt = None,
) -> None:
    """Compute a zoom window afresh at a new resolution (its own store), then render it."""
    from pipeline.store import saved_job

    _, info = open_store_map(store)
    if name not in info.zooms:
        known = ", ".join(sorted(info.zooms)) or "none"
        raise CommandError(f"the store's job has no zoom {name!r} (it has: {known})")
    if resolution < 1:
        raise CommandError(f"--resolution: expected a positive number, got {resolution}")
    zoom_job = _zoom_job(saved_job(store), name, resolution)
    rows = zoom_job.grid.resolution[1]
    terminal().print(f"computing {resolution} x {rows} cells of {name!r} into {zoom_job.store}")
    summary = _run_zoom(zoom_job, workers)
    if summary.tasks == 0:
        terminal().print(f"{zoom_job.store} was already complete")
    else:
        terminal().print(f"computed {summary.computed:,} cells in {summary.wall_s:.1f} s")
    levels, zoom_info = open_store_map(zoom_job.store)
    scale = colour_scale(zoom_info, scheme, "bmy", None)
    write_renders(
        zoom_job.store, levels, zoom_info, scale, default_out(store, out), [], True, island
    )


def _zoom_job(job: Job, name: str, resolution: int) -> Job:
    # The window at `resolution` cells along θ1 (rows keep its aspect ratio), into a store
    # beside the original named after the window and the resolution.
    from pipeline.config import load_job

    window = job.zooms[name]
    aspect = (window.theta2[1] - window.theta2[0]) / (window.theta1[1] - window.theta1[0])
    rows = max(1, round(resolution * aspect))
    config = job.model_dump(mode="json")
    config["grid"] |= {
        "theta1": list(window.theta1),
        "theta2": list(window.theta2),
        "resolution": [resolution, rows],
        "tile": [min(resolution, 256), min(rows, 256)],
    }
    stem = location_name(job.store).removesuffix(".zarr")
    config["store"] = str(sibling(job.store, f"{stem}-{name}-{resolution}.zarr"))
    config["zooms"] = {}
    return load_job(config)


def cluster_for(job: Job, workers: int | None, jobs: Sequence[Job] | None = None) -> Cluster:
    """--workers, else the job's scheduler, else its LocalCluster size (none: here; `auto`:
    decided by the work of `jobs`, by default the job itself).
    """
    from pipeline.compute.cluster import choose_cluster
    from pipeline.config import Cluster

    if workers is not None:
        return Cluster(workers=workers)
    if not job.cluster.is_local:
        return job.cluster
    return choose_cluster(
        Cluster(workers=job.cluster.workers or 0), [job] if jobs is None else jobs
    )


def _run_zoom(job: Job, workers: int | None) -> RunSummary:
    """Run a job on the job's scheduler, a LocalCluster of `workers`, or here (workers 0)."""
    from pipeline.compute import cluster_client, run_job

    with (
        cluster_client(cluster_for(job, workers), started=say_cluster_started) as client,
        JobProgress(location_name(job.store)) as progress,
    ):
        say_dashboard(client)
        return run_job(job, client=client, progress=progress)


# (command, an example for its --help), registered by cli/app.py.
COMMANDS = [(zoom, "dpfractal zoom out/seed.zarr bud --resolution 1024")]
