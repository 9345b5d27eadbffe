"""The job commands: run, resume, status and submit."""

from __future__ import annotations

from datetime import datetime
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from pipeline.cli.options import SchedulerOpt, WorkersOpt, store_option
from pipeline.cli.progress import JobProgress, terminal
from pipeline.cli.reports import print_report, report, say_cluster_started, say_dashboard
from pipeline.cli.stores import whether_a_store

# The kernels (numba), dask, distributed and zarr load inside the commands that use them, so
# that `--help` and a config error answer at once (tests/test_startup.py).
if TYPE_CHECKING:
    from distributed import Client

    from pipeline.compute import RunSummary
    from pipeline.config import Cluster, Job

__all__ = ["COMMANDS", "cluster_settings", "run_jobs"]


def cluster_settings(job: Job, scheduler: str | None, workers: int | None) -> Cluster:
    """The cluster of --scheduler or --workers, else the job's own."""
    from pipeline.config import Cluster

    if scheduler is not None and workers is not None:
        raise typer.BadParameter("give either --scheduler or --workers, not both")
    if scheduler is not None:
        return Cluster(scheduler=scheduler)
    if workers is not None:
        return Cluster(workers=workers)
    return job.cluster


def run_jobs(jobs: list[Job], cluster: Cluster, repair: bool = False) -> list[RunSummary]:
    """Run jobs in turn on one cluster, each with a progress bar and a report.

    Every store is checked before the cluster starts, so a store of another job is refused at
    once; an interrupted run says which store to resume. With `repair`, each store is verified
    first and its damaged tiles are marked pending, so the run computes them again.
    """
    import kernels
    from pipeline.compute import cluster_client, run_job
    from pipeline.compute.cluster import choose_cluster
    from pipeline.compute.sweeps import run_sweep
    from pipeline.compute.warmup import job_kernels, warm_up
    from pipeline.errors import Interrupted
    from pipeline.locations import location_name
    from pipeline.store import check_store, job_store
    from pipeline.store.horizons import extension_under_way
    from pipeline.tiling import lost_symmetry

    fresh = {job.store: check_store(job, kernels.KERNEL_VERSION) for job in jobs}
    chosen = choose_cluster(cluster, jobs)  # `workers: auto`: here, or a LocalCluster
    if chosen != cluster and chosen.workers == 0:
        terminal().print("workers: auto: a small job, computed in this process")
    cluster = chosen
    if cluster.scheduler is None and cluster.scheduler_file is None:
        # This machine computes: compile cold kernels once, before the workers start.
        needed = list(dict.fromkeys(k for job in jobs for k in job_kernels(job)))
        warm_up(needed, terminal().print, here=cluster.workers == 0)
    summaries = []
    with cluster_client(cluster, started=say_cluster_started) as client:
        say_dashboard(client)
        for job in jobs:
            note = lost_symmetry(job.grid)
            if note is not None:
                terminal().print(f"note: {location_name(job.store)}: {note}")
            try:
                if repair and not fresh[job.store]:  # a store to create has nothing to repair
                    _mark_damage_pending(job, client)
                # Finishing an extension: its tasks differ a hundredfold in work; count cells.
                extending = not fresh[job.store] and extension_under_way(job_store(job))
                count = "cells" if extending else "tasks"
                label = location_name(job.store)
                with JobProgress(label, count=count) as progress:
                    runner = run_job if job.sweep is None else run_sweep
                    summaries.append(runner(job, client, progress))
            except Interrupted as exc:
                exc.store = str(job.store)
                raise
            report(job, summaries[-1])
    return summaries


def _mark_damage_pending(job: Job, client: Client | None) -> None:
    # Verify, then mark the damaged tiles pending so that the run computes them with the rest.
    # The lock is let go between this and the run (which takes it again): a driver starting in
    # between would compute the same tiles, to the same bytes.
    from pipeline.compute import mark_pending, verify_job
    from pipeline.locations import location_name
    from pipeline.store import job_store, lock_store

    with JobProgress(f"verify {location_name(job.store)}") as progress:
        found = verify_job(job, client, progress)
    print_report(found, job.store)
    with lock_store(job_store(job)):
        mark_pending(job, found)


def run(
    configs: Annotated[list[Path], typer.Argument(help="Job config YAML files, run in turn.")],
    store: Annotated[
        str | None,
        typer.Option("--store", help="Store path or URL, instead of the config's."),
    ] = None,
    scheduler: SchedulerOpt = None,
    workers: WorkersOpt = None,
) -> None:
    """Compute each job into its zarr store, resuming a store made by the same job.

    All jobs run on one cluster: that of --scheduler or --workers, else the first job's.
    """
    from pipeline.config import load_job

    jobs = [load_job(path) for path in configs]  # every config is checked before any runs
    if store is not None:
        if len(jobs) != 1:
            raise typer.BadParameter("--store takes exactly one CONFIG", param_hint="--store")
        jobs = [jobs[0].model_copy(update={"store": store_option(store)})]
    run_jobs(jobs, cluster_settings(jobs[0], scheduler, workers))


def resume(
    store: Annotated[str, typer.Argument(help="A store made by `dpfractal run` (path or URL).")],
    scheduler: SchedulerOpt = None,
    workers: WorkersOpt = None,
    repair: Annotated[
        bool,
        typer.Option("--repair", help="Verify the store first and recompute its damaged tiles."),
    ] = False,
) -> None:
    """Continue a job from the config saved in its store (even one stopped while created)."""
    whether_a_store(store)
    from pipeline.store import saved_job

    job = saved_job(store, interrupted=True)
    run_jobs([job], cluster_settings(job, scheduler, workers), repair=repair)


def status(
    store: Annotated[str, typer.Argument(help="A store made by `dpfractal run` (path or URL).")],
) -> None:
    """Show tiles and points done, whether a driver is running, and when it last advanced."""
    whether_a_store(store)
    from pipeline.store import done_tiles, is_locked, job_store, last_advanced, saved_job
    from pipeline.tiling import plan_tiles

    job = saved_job(store)
    if job.sweep is not None:
        from pipeline.cli.sweeps import sweep_status

        return sweep_status(job)
    plan = plan_tiles(job.grid)
    done = done_tiles(job_store(job), plan)
    n_rows, n_cols = job.grid.shape
    points_total, points_done = n_rows * n_cols, sum(tile.size for tile in done)
    advanced = last_advanced(job_store(job))
    ago = None if advanced is None else (datetime.now().astimezone() - advanced).total_seconds()
    if len(done) == len(plan):
        state = "complete"
    elif is_locked(job_store(job)):
        state = "running (a driver holds the store)"
    else:
        state = _without_driver(job)
    when = "never" if advanced is None else f"{advanced:%Y-%m-%d %H:%M:%S} ({ago:.0f} s ago)"
    terminal().print(f"store: {job.store}")
    terminal().print(
        f"job: {n_cols} x {n_rows} cells, {job.flip.pendulum} pendulum, t_max {job.flip.t_max} s,"
        f" hash {job.result_hash()[:12]}"
    )
    terminal().print(f"tiles: {len(done)} / {len(plan)} done ({len(done) / len(plan):.1%})")
    terminal().print(
        f"points: {points_done:,} / {points_total:,} done ({points_done / points_total:.1%})"
    )
    terminal().print(f"state: {state}")
    terminal().print(f"horizon: {_horizon(job)}")
    terminal().print(f"last advanced: {when}")
    terminal().print(f"verified: {_verified(job, advanced)}")
    from pipeline.explorer.cache import cache_size

    live = cache_size(job.store)
    size = "none" if live is None else f"{live / 2**20:.1f} MB"
    terminal().print(f"live-detail cache: {size} (`explore` computes past the stored cells)")


def _horizon(job: Job) -> str:
    from pipeline.store import job_store
    from pipeline.store.horizons import extension_under_way, horizon_history, tile_horizons
    from pipeline.tiling import plan_tiles

    history = horizon_history(job_store(job))
    ladder = " -> ".join(f"{rung.get('t_max'):g} s" for rung in history) or f"{job.flip.t_max:g} s"
    under_way = extension_under_way(job_store(job))
    if under_way is None:
        return ladder
    plan = plan_tiles(job.grid)
    moved = sum(h == job.flip.t_max for h in tile_horizons(job_store(job), plan).values())
    return (
        f"{ladder}; extending to {under_way.get('to'):g} s: {moved} / {len(plan)} tiles there "
        f"(`dpfractal resume {job.store}` finishes it if no driver runs)"
    )


def _without_driver(job: Job) -> str:
    # No driver: a job submitted to a cluster may still be running there; ask its scheduler.
    from pipeline.compute import tasks_on_scheduler
    from pipeline.store import job_store, read_record

    resume = f"`dpfractal resume {job.store}` continues it"
    submitted = read_record(job_store(job), "submitted")
    if submitted is None or not all(
        isinstance(submitted.get(key), str) for key in ("scheduler", "key_prefix")
    ):
        return f"incomplete, no driver ({resume})"
    where = f"submitted to {submitted['scheduler']} at {submitted.get('at', '?')}"
    left = tasks_on_scheduler(submitted["scheduler"], str(submitted.get("key_prefix", "")))
    if left is None:
        return f"incomplete, no driver; {where}, which does not answer ({resume})"
    if left == 0:
        return f"incomplete, no driver; {where}, which holds none of its tasks ({resume})"
    return f"running on the cluster: {where}, {left} of its tasks still there"


def _verified(job: Job, advanced: datetime | None) -> str:
    from pipeline.store import job_store, read_record

    record = read_record(job_store(job), "verified")
    if record is None:
        return f"never (`dpfractal verify {job.store}` reads and checks every chunk)"
    at = record.get("at", "?")
    if record.get("map_last_advanced") != (None if advanced is None else advanced.isoformat()):
        return f"{at}, before the last tiles landed (`dpfractal verify {job.store}` again)"
    return (
        f"{at}: {record.get('intact')} tiles intact, {record.get('pending')} pending, "
        f"{record.get('damaged')} damaged"
        + ("" if record.get("checksummed") else " (the store has no chunk checksums)")
    )


def submit(
    config: Annotated[Path, typer.Argument(help="Job config YAML file.")],
    scheduler: Annotated[
        str, typer.Option("--scheduler", help="Address of a running dask scheduler.")
    ],
    store: Annotated[
        str | None,
        typer.Option("--store", help="Store path or URL, instead of the config's."),
    ] = None,
) -> None:
    """Hand a job to a running cluster and return; `dpfractal status` follows it."""
    from pipeline.compute import cluster_client, submit_job
    from pipeline.config import Cluster, load_job

    job = load_job(config)
    if job.sweep is not None:
        raise typer.BadParameter(f"{config} is a sweep: `dpfractal run --scheduler` runs it")
    if store is not None:
        job = job.model_copy(update={"store": store_option(store)})
    with cluster_client(Cluster(scheduler=scheduler)) as client:
        assert client is not None  # a scheduler address always gives a client
        count = submit_job(job, client, scheduler)
    terminal().print(
        f"submitted {count} tasks for {job.store}; follow with: dpfractal status {job.store}"
    )


# (command, an example for its --help), registered by cli/app.py.
COMMANDS = [
    (run, "dpfractal run configs/quickstart.yaml --workers 2"),
    (resume, "dpfractal resume out/quickstart.zarr --workers 2"),
    (status, "dpfractal status out/quickstart.zarr"),
    (submit, "dpfractal submit configs/seed-10M.yaml --scheduler tcp://127.0.0.1:8786"),
]
