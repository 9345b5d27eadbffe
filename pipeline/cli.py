"""The `dpfractal` command: run, resume, follow and submit flip-time map jobs.

Exit status: 0 done, 1 the run failed (cluster unreachable, a task raised), 2 a config, usage or
store problem (bad config, a store of another job, a store in use). The dask cluster is made
here and only here, and passed to the pipeline.
"""

from __future__ import annotations

import contextlib
import logging
import math
import sys
import time
from collections.abc import Iterator
from datetime import datetime
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.console import Console

from pipeline import picture_commands
from pipeline.config import Cluster, ConfigError, Job, load_job
from pipeline.progress import RichProgress
from pipeline.scheduler import RunSummary, TaskFailed, run_job, submit_job
from pipeline.store import StoreError, done_tiles, is_locked, last_advanced, saved_job
from pipeline.tiling import lost_symmetry, plan_tiles

if TYPE_CHECKING:
    from distributed import LocalCluster

__all__ = ["ClusterUnreachable", "app", "cluster_client", "local_cluster", "main"]

app = typer.Typer(
    name="dpfractal",
    help="The double pendulum flip-time fractal: compute maps into zarr stores and draw them.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
picture_commands.register(app)

Scheduler = Annotated[
    str | None,
    typer.Option("--scheduler", help="Address of a running dask scheduler, e.g. tcp://host:8786."),
]
Workers = Annotated[
    int | None,
    typer.Option(
        "--workers",
        min=0,
        help="Worker processes of a local cluster; 0 computes in this process, without dask.",
    ),
]


# A store without a driver whose last tile landed this recently (s) is taken as running.
_RECENT_S = 120

# Seconds to wait for a scheduler before giving up (distributed retries refused connections).
CONNECT_TIMEOUT_S = 10


class _Failure(Exception):
    """A run that failed for a reason outside the config: exit status 1."""


class ClusterUnreachable(_Failure):
    """No scheduler answered at the address given."""


def _console() -> Console:
    # soft_wrap: long paths and messages stay on one line for grep and for tests.
    return Console(soft_wrap=True, highlight=False)


def _error(message: str) -> None:
    typer.echo(f"error: {message}", err=True)


def _cluster_settings(job: Job, scheduler: str | None, workers: int | None) -> Cluster:
    if scheduler is not None and workers is not None:
        raise typer.BadParameter("give either --scheduler or --workers, not both")
    if scheduler is not None:
        return Cluster(scheduler=scheduler)
    if workers is not None:
        return Cluster(workers=workers)
    return job.cluster


@contextlib.contextmanager
def _spawn_without_main_script() -> Iterator[None]:
    """Keep spawned workers from re-running the `dpfractal` script's imports.

    multiprocessing's spawn re-executes a script `__main__` in every child; for the console
    script that imports this module and the picture commands (datashader, matplotlib), seconds
    per worker on 2 cores. Workers need only `pipeline.scheduler`, imported by name.
    """
    main_module = sys.modules.get("__main__")
    path = getattr(main_module, "__file__", None)
    if main_module is None or path is None or getattr(main_module, "__spec__", None) is not None:
        yield  # `python -m ...` or an interactive session: nothing is re-executed by path
        return
    del main_module.__file__
    try:
        yield
    finally:
        main_module.__file__ = path


def local_cluster(workers: int) -> LocalCluster:
    """A LocalCluster of single-threaded worker processes, without a dashboard."""
    from distributed import LocalCluster

    with _spawn_without_main_script():
        return LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            # The scheduler serves its HTTP routes even without a dashboard, by default on
            # 8787, and warns when that port is taken; a free port on loopback avoids both.
            scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
            # Import the task code (numba kernels included) while the cluster starts, not
            # inside the first task's timing.
            preload=["pipeline.scheduler"],
            silence_logs=logging.WARNING,
        )


@contextlib.contextmanager
def cluster_client(cluster: Cluster) -> Iterator[object | None]:
    """A dask client for the settings: None (in-process), a LocalCluster's, or a scheduler's."""
    if cluster.scheduler is None and cluster.workers == 0:
        yield None
        return
    from distributed import Client

    if cluster.scheduler is not None:
        try:
            client = Client(cluster.scheduler, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError) as exc:
            raise ClusterUnreachable(
                f"cannot reach the scheduler at {cluster.scheduler} ({exc})"
            ) from None
        with client:
            yield client
        return
    start = time.perf_counter()
    with local_cluster(cluster.workers or 1) as local, Client(local) as client:
        _console().print(
            f"local cluster: {cluster.workers} worker processes up in "
            f"{time.perf_counter() - start:.1f} s"
        )
        yield client


def _report(job: Job, summary: RunSummary, console: Console) -> None:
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


def _run_jobs(jobs: list[Job], cluster: Cluster) -> None:
    console = _console()
    with cluster_client(cluster) as client:
        for job in jobs:
            note = lost_symmetry(job.grid)
            if note is not None:
                console.print(f"note: {job.store.name}: {note}")
            with RichProgress(job.store.name, console=console) as progress:
                summary = run_job(job, client, progress)  # type: ignore[arg-type]
            _report(job, summary, console)


@app.command(
    epilog="Example:  dpfractal run configs/quickstart.yaml --workers 2",
)
def run(
    configs: Annotated[list[Path], typer.Argument(help="Job config YAML files, run in turn.")],
    store: Annotated[
        Path | None, typer.Option("--store", help="Store path, instead of the config's.")
    ] = None,
    scheduler: Scheduler = None,
    workers: Workers = None,
) -> None:
    """Compute each job into its zarr store, resuming a store made by the same job.

    All jobs run on one cluster: that of --scheduler or --workers, else the first job's.
    """
    jobs = [load_job(path) for path in configs]  # every config is checked before any runs
    if store is not None:
        if len(jobs) != 1:
            raise typer.BadParameter("--store takes exactly one CONFIG", param_hint="--store")
        jobs = [jobs[0].model_copy(update={"store": store.resolve()})]
    _run_jobs(jobs, _cluster_settings(jobs[0], scheduler, workers))


@app.command(epilog="Example:  dpfractal resume out/quickstart.zarr --workers 2")
def resume(
    store: Annotated[Path, typer.Argument(help="A store made by `dpfractal run`.")],
    scheduler: Scheduler = None,
    workers: Workers = None,
) -> None:
    """Continue a job from the config saved in its store."""
    job = saved_job(store)
    _run_jobs([job], _cluster_settings(job, scheduler, workers))


@app.command(epilog="Example:  dpfractal status out/quickstart.zarr")
def status(store: Annotated[Path, typer.Argument(help="A store made by `dpfractal run`.")]) -> None:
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
    console = _console()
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


@app.command(
    epilog="Example:  dpfractal submit configs/seed-10M.yaml --scheduler tcp://127.0.0.1:8786"
)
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
        count = submit_job(job, client)  # type: ignore[arg-type]
    _console().print(
        f"submitted {count} tasks for {job.store}; follow with: dpfractal status {job.store}"
    )


def main(argv: list[str] | None = None) -> int:
    """Run the command line (argv without the program name) and return its exit status."""
    if not logging.getLogger().handlers:
        logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    command = typer.main.get_command(app)
    try:
        result = command.main(args=argv, prog_name="dpfractal", standalone_mode=False)
    except (ConfigError, StoreError) as exc:
        _error(str(exc))
        return 2
    except (_Failure, TaskFailed) as exc:
        _error(f"{exc}; finished tiles are kept, rerun to continue")
        return 1
    except typer.TyperException as exc:  # usage errors from typer's parser, exit status 2
        show = getattr(exc, "show", None)
        show() if show is not None else _error(exc.format_message())
        return exc.exit_code
    except typer.Abort:
        _error("aborted")
        return 130
    return result if isinstance(result, int) else 0
