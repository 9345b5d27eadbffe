"""The verify command: read every chunk of a store, check it, and repair what is damaged."""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated

import typer

from pipeline.cli.jobs import cluster_settings
from pipeline.cli.options import CommandError, SchedulerOpt, WorkersOpt
from pipeline.cli.progress import JobProgress, terminal
from pipeline.cli.reports import print_report, say_cluster_started
from pipeline.cli.stores import whether_a_store
from pipeline.errors import StoreDamaged
from pipeline.locations import location_name

if TYPE_CHECKING:  # imported by the command itself, so that --help loads none of them
    from pipeline.compute import VerifyReport
    from pipeline.config import Job

__all__ = ["COMMANDS", "verify"]

# Up to this many cells a store is verified in this process (reading and checking 10 M cells
# takes seconds); larger ones on the job's cluster, as --scheduler or --workers may ask anyway.
LOCAL_CELLS = 1 << 24


def _record(job: Job, report: VerifyReport) -> None:
    from pipeline.compute import record_verification
    from pipeline.store import StoreLocked, job_store, lock_store

    try:
        with lock_store(job_store(job)):
            record_verification(job, report)
    except StoreLocked:
        terminal().print("note: a driver holds the store, so this verification is not recorded")


def verify(
    store: Annotated[str, typer.Argument(help="A store made by `dpfractal run` (path or URL).")],
    recompute: Annotated[
        float,
        typer.Option(help="Also recompute this fraction of the tiles and compare bit for bit."),
    ] = 0.0,
    seed: Annotated[
        int | None, typer.Option(help="Seed of the tiles --recompute picks (default: random).")
    ] = None,
    repair: Annotated[
        bool, typer.Option("--repair", help="Recompute exactly the damaged tiles.")
    ] = False,
    scheduler: SchedulerOpt = None,
    workers: WorkersOpt = None,
) -> None:
    """Read every chunk of a store and check that its values agree with each other.

    Exit status 3 when damage is found (and not repaired).
    """
    if not 0.0 <= recompute <= 1.0:
        raise CommandError(f"--recompute: expected a fraction in [0, 1], got {recompute}")
    whether_a_store(store)
    import kernels
    from pipeline.compute import cluster_client, repair_tiles, verify_job
    from pipeline.config import Cluster
    from pipeline.store import check_store, job_store, saved_job
    from pipeline.store.horizons import extension_under_way

    job = saved_job(store)
    under_way = extension_under_way(job_store(job))
    if under_way is not None:
        # Tiles at two horizons: the rules of either would call the other damaged.
        raise CommandError(
            f"{job.store} is being extended to {under_way.get('to')} s: "
            f"`dpfractal resume {job.store}` finishes that first"
        )
    if recompute or repair:  # computing with another kernel than the store's would differ
        check_store(job, kernels.KERNEL_VERSION)
    if (
        scheduler is None
        and workers is None
        and job.grid.shape[0] * job.grid.shape[1] <= LOCAL_CELLS
    ):
        cluster = Cluster(workers=0)
    else:
        cluster = cluster_settings(job, scheduler, workers)
    with cluster_client(cluster, started=say_cluster_started) as client:
        with JobProgress(f"verify {location_name(job.store)}") as progress:
            report = verify_job(job, client, progress, recompute, seed)
        print_report(report, job.store)
        broken = [check.tile for check in report.damaged]
        if repair and (broken or report.coordinate_problems):
            with JobProgress(f"repair {location_name(job.store)}") as progress:
                repair_tiles(job, report, client, progress)
            with JobProgress(f"verify {location_name(job.store)}") as progress:
                report = verify_job(job, client, progress)
            terminal().print(f"repaired {len(broken)} tiles; verified again:")
            print_report(report, job.store)
    _record(job, report)
    damaged = len(report.damaged) + len(report.coordinate_problems)
    if damaged:
        hint = "" if repair else f"; `dpfractal verify {job.store} --repair` recomputes them"
        raise StoreDamaged(f"{job.store}: {damaged} damaged tiles or coordinates{hint}")


# (command, an example for its --help), registered by cli/app.py.
COMMANDS = [(verify, "dpfractal verify out/seed-10M.zarr --recompute 0.05 --repair")]
