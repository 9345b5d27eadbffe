"""The job commands: run, resume, status and submit."""

from __future__ import annotations

import math
from datetime import datetime
from pathlib import Path
from typing import Annotated

import typer

from pipeline.cli.options import SchedulerOpt, WorkersOpt
from pipeline.cli.progress import JobProgress, console
from pipeline.compute import RunSummary, cluster_client, run_job, submit_job
from pipeline.config import Cluster, Job, load_job
from pipeline.store import done_tiles, is_locked, last_advanced, saved_job
from pipeline.tiling import lost_symmetry, plan_tiles

__all__ = ["COMMANDS", "cluster_settings", "report", "run_jobs", "say_cluster_started"]

# A store without a driver whose last tile landed this recently (s) is taken as running.
_RECENT_S = 120


def cluster_settings(job: Job, scheduler: str | None, workers: int | None) -> Cluster:
    """The cluster of --scheduler or --workers, else the job's own."""
    if scheduler is not None and workers is not None:
        raise typer.BadParameter("give either --scheduler or --workers, not both")
    if scheduler is not None:
        return Cluster(scheduler=scheduler)
    if workers is not None:
        return Cluster(workers=workers)
    return job.cluster


def say_cluster_started(workers: int, seconds: float) -> None:
    """Report a LocalCluster coming up (the `started` hook of `cluster_client`)."""
    console.print(f"local cluster: {workers} worker processes up in {seconds:.1f} s")


def report(job: Job, summary: RunSummary) -> None:
    """Print what a run did: points, rate, and where the workers' time went."""
    if summary.tasks == 0:
        console.print(f"{job.store}: complete ({summary.tiles_total} tiles), nothing to do")
        return
    rate = summary.points / summary.wall_s if summary.wall_s > 0 else math.inf
    other = max(0.0, 1.0 - summary.kernel_share - summary.write_share)
    console.print(
        f"{job.store}: {summary.points:,} points ({summary.tasks} tasks, "
        f"{summary.tiles_before} of {summary.tiles_total} tiles done before) in "
        f"{summary.wall_s:.2f} s, {rate:,.0f} points/s"
    )
    console.print(
        f"  time of {summary.workers} worker(s): kernel {summary.kernel_share:.1%}, "
        f"zarr writes {summary.write_share:.1%}, scheduling, transfer and idle {other:.1%}"
    )


def run_jobs(jobs: list[Job], cluster: Cluster) -> list[RunSummary]:
    """Run jobs in turn on one cluster, each with a progress bar and a report."""
    summaries = []
    with cluster_client(cluster, started=say_cluster_started) as client:
        for job in jobs:
            note = lost_symmetry(job.grid)
            if note is not None:
                console.print(f"note: {job.store.name}: {note}")
            with JobProgress(job.store.name, console=console) as progress:
                summaries.append(run_job(job, client, progress))
            report(job, summaries[-1])
    return summaries


def run(
    configs: Annotated[list[Path], typer.Argument(help="Job config YAML files, run in turn.")],
    store: Annotated[
        Path | None, typer.Option("--store", help="Store path, instead of the config's.")
    ] = None,
    scheduler: SchedulerOpt = None,
    workers: WorkersOpt = None,
) -> None:
    """Compute each job into its zarr store, resuming a store made by the same job.

    All jobs run on one cluster: that of --scheduler or --workers, else the first job's.
    """
    jobs = [load_job(path) for path in configs]  # every config is checked before any runs
    if store is not None:
        if len(jobs) != 1:
            raise typer.BadParameter("--store takes exactly one CONFIG", param_hint="--store")
        jobs = [jobs[0].model_copy(update={"store": store.resolve()})]
    run_jobs(jobs, cluster_settings(jobs[0], scheduler, workers))


def resume(
    store: Annotated[Path, typer.Argument(help="A store made by `dpfractal run`.")],
    scheduler: SchedulerOpt = None,
    workers: WorkersOpt = None,
) -> None:
    """Continue a job from the config saved in its store."""
    job = saved_job(store)
    run_jobs([job], cluster_settings(job, scheduler, workers))


def status(
    store: Annotated[Path, typer.Argument(help="A store made by `dpfractal run`.")],
) -> None:
    """Show tiles and points done, whether a driver is running, and when it last advanced."""
    job = saved_job(store)
    plan = plan_tiles(job.grid)
    done = done_tiles(job.store, plan)
    n_rows, n_cols = job.grid.shape
    points_total, points_done = n_rows * n_cols, sum(tile.size for tile in done)
    advanced = last_advanced(job.store)
    ago = None if advanced is None else (datetime.now().astimezone() - advanced).total_seconds()
    if len(done) == len(plan):
        state = "complete"
    elif is_locked(job.store):
        state = "running (a driver holds the store)"
    elif ago is not None and ago < _RECENT_S:
        state = "incomplete, no driver; tiles landed recently, so a submitted job may be running"
    else:
        state = "incomplete, no driver (`dpfractal resume STORE` continues it)"
    when = "never" if advanced is None else f"{advanced:%Y-%m-%d %H:%M:%S} ({ago:.0f} s ago)"
    console.print(f"store: {job.store}")
    console.print(
        f"job: {n_cols} x {n_rows} cells, {job.flip.pendulum} pendulum, t_max {job.flip.t_max} s,"
        f" hash {job.result_hash()[:12]}"
    )
    console.print(f"tiles: {len(done)} / {len(plan)} done ({len(done) / len(plan):.1%})")
    console.print(
        f"points: {points_done:,} / {points_total:,} done ({points_done / points_total:.1%})"
    )
    console.print(f"state: {state}")
    console.print(f"last advanced: {when}")


def submit(
    config: Annotated[Path, typer.Argument(help="Job config YAML file.")],
    scheduler: Annotated[
        str, typer.Option("--scheduler", help="Address of a running dask scheduler.")
    ],
    store: Annotated[
        Path | None, typer.Option("--store", help="Store path, instead of the config's.")
    ] = None,
) -> None:
    """Hand a job to a running cluster and return; `dpfractal status` follows it."""
    job = load_job(config)
    if store is not None:
        job = job.model_copy(update={"store": store.resolve()})
    with cluster_client(Cluster(scheduler=scheduler)) as client:
        assert client is not None  # a scheduler address always gives a client
        count = submit_job(job, client)
    console.print(
        f"submitted {count} tasks for {job.store}; follow with: dpfractal status {job.store}"
    )


# (command, an example for its --help), registered by cli/app.py.
COMMANDS = [
    (run, "dpfractal run configs/quickstart.yaml --workers 2"),
    (resume, "dpfractal resume out/quickstart.zarr --workers 2"),
    (status, "dpfractal status out/quickstart.zarr"),
    (submit, "dpfractal submit configs/seed-10M.yaml --scheduler tcp://127.0.0.1:8786"),
]
