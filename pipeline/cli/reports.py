"""What the command line reports when work is done: runs, verifications, cluster start-up."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

from pipeline.cli.progress import terminal

if TYPE_CHECKING:
    from distributed import Client

    from pipeline.compute import RunSummary, VerifyReport
    from pipeline.config import Job

__all__ = [
    "print_report",
    "report",
    "say_cluster_started",
    "say_dashboard",
    "say_sizes_skipped",
]


def say_cluster_started(workers: int, seconds: float) -> None:
    """Report a LocalCluster coming up (the `started` hook of `cluster_client`)."""
    terminal().print(f"local cluster: {workers} worker processes up in {seconds:.1f} s")


def say_dashboard(client: Client | None) -> None:
    """Print the dask dashboard's link of the cluster a command uses, as dask users expect."""
    from pipeline.compute import dashboard_link

    link = dashboard_link(client)
    if link is not None:
        terminal().print(f"dask dashboard: {link}")


def report(job: Job, summary: RunSummary) -> None:
    """Print what a run did: points, rate, and where the workers' time went."""
    if summary.tasks == 0:
        terminal().print(f"{job.store}: complete ({summary.tiles_total} tiles), nothing to do")
        return
    rate = summary.points / summary.wall_s if summary.wall_s > 0 else math.inf
    other = max(0.0, 1.0 - summary.kernel_share - summary.write_share)
    terminal().print(
        f"{job.store}: {summary.points:,} points ({summary.tasks} tasks, "
        f"{summary.tiles_before} of {summary.tiles_total} tiles done before) in "
        f"{summary.wall_s:.2f} s, {rate:,.0f} points/s"
    )
    terminal().print(
        f"  time of {summary.workers} worker(s): kernel {summary.kernel_share:.1%}, "
        f"zarr writes {summary.write_share:.1%}, scheduling, transfer and idle {other:.1%}"
    )


def print_report(report: VerifyReport, location: Path | str) -> None:
    """What a verification found, one line per damaged tile."""
    sums = "chunks checksummed (CRC-32C, checked on every read)"
    if not report.checksummed:
        sums = (
            "chunks NOT checksummed (a store made before dpfractal checksummed its chunks): a "
            "bit flip inside a chunk can pass unseen; the consistency checks still ran"
        )
    terminal().print(f"verify {location}: {len(report.checks)} tiles, {sums}")
    recomputed = ""
    if report.recomputed:
        differ = sum(check.recomputed and check.state == "damaged" for check in report.checks)
        same = "all bit-identical" if not differ else f"{differ} differ"
        recomputed = f"; {report.recomputed} recomputed: {same}"
    terminal().print(
        f"  {len(report.tiles('intact'))} intact, {len(report.tiles('pending'))} pending "
        f"(not computed yet), {len(report.damaged)} damaged{recomputed}"
    )
    for problem in report.coordinate_problems:
        terminal().print(f"  damaged coordinates: {problem}")
    for check in report.damaged:
        terminal().print(f"  damaged {check.describe()}")


def say_sizes_skipped(sizes: list[int], across: int, native: bool) -> None:
    """One line for the sizes (px) not drawn because the view has no more than `across` cells
    along its longer side: an image that large would only repeat cells.
    """
    skipped = sorted({size for size in sizes if size >= across})
    if not skipped:
        return
    listed = ", ".join(map(str, skipped[:-1])) + " and " if len(skipped) > 1 else ""
    which = f"{'sizes' if len(skipped) > 1 else 'size'} {listed}{skipped[-1]} px"
    instead = (
        f"the native image ({across} px) shows every cell"
        if native
        else "--native draws one pixel per cell"
    )
    terminal().print(f"{which} not drawn: the view is only {across} cells across; {instead}")
