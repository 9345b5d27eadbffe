"""The horizon command: extend a finished map to a later t_max."""

from __future__ import annotations

from typing import Annotated

import typer

from pipeline.cli.jobs import cluster_settings
from pipeline.cli.options import SchedulerOpt, WorkersOpt
from pipeline.cli.progress import JobProgress
from pipeline.cli.reports import report, say_cluster_started
from pipeline.cli.stores import whether_a_store
from pipeline.errors import Interrupted, UserError
from pipeline.locations import location_name

__all__ = ["COMMANDS"]

_CONFIG_SUFFIXES = (".yaml", ".yml")


def extend(
    target: Annotated[
        str,
        typer.Argument(
            help="A finished store (path or URL), or a job config whose store to extend to its "
            "flip.t_max."
        ),
    ],
    t_max: Annotated[
        float | None,
        typer.Option("--t-max", help="The new horizon (s), longer than the stored one."),
    ] = None,
    scheduler: SchedulerOpt = None,
    workers: WorkersOpt = None,
) -> None:
    """Extend a finished map to a longer t_max: only the cells still swinging are integrated,
    each from where it stopped, and the store becomes byte for byte a fresh run at that t_max.

    An interrupted extension is finished by running this again or by `dpfractal resume`.
    """
    if not target.endswith(_CONFIG_SUFFIXES):
        if t_max is None:
            raise UserError(f"give the new horizon: dpfractal extend {target} --t-max SECONDS")
        whether_a_store(target)  # before zarr and the kernels load
    import kernels
    from pipeline.compute import check_extension, cluster_client, extend_job
    from pipeline.compute.cluster import choose_cluster
    from pipeline.config import load_job
    from pipeline.store import saved_job

    if target.endswith(_CONFIG_SUFFIXES):
        wanted = load_job(target)
        stored = saved_job(wanted.store)
        if t_max is not None:
            wanted = wanted.model_copy(
                update={"flip": wanted.flip.model_copy(update={"t_max": t_max})}
            )
    else:
        stored = saved_job(target)
        wanted = stored.model_copy(update={"flip": stored.flip.model_copy(update={"t_max": t_max})})
    check_extension(stored, wanted, kernels.KERNEL_VERSION)  # before a cluster starts
    # `workers: auto` sizes the extension by the whole map at the new horizon: at most what the
    # cells still swinging need.
    cluster = choose_cluster(cluster_settings(stored, scheduler, workers), [wanted])
    with cluster_client(cluster, started=say_cluster_started) as client:
        label = f"{location_name(stored.store)} to {wanted.flip.t_max:g} s"
        try:
            with JobProgress(label, count="cells") as progress:
                summary = extend_job(stored, wanted, client, progress)
        except Interrupted as exc:
            exc.store = str(stored.store)
            raise
    report(wanted, summary)


# (command, an example for its --help), registered by cli/app.py.
COMMANDS = [(extend, "dpfractal extend out/quickstart.zarr --t-max 50")]
