"""A sweep against its standalone jobs: one sweep job of N maps versus the N jobs, in one run.

The sweep is configs/sweep-mass-ratio.yaml's (point masses, mass2 swept on a log scale) with
--maps values from 0.25 to 4 at --resolution (default: the issue's target, 9 maps at 512 x 512).
Both run in this process, one tile after another (default), or on one LocalCluster of
--workers (start-up excluded); the kernels are warmed first. Prints the kernel seconds (the sum
of the tile tasks' time in the kernel), the wall seconds and, in this process, the CPU seconds
of each (the figure least moved by other work on a shared machine), their ratios (target: the
sweep within 10 % of the sum of the standalone jobs), and checks that every slice of the sweep
equals its standalone store byte for byte. --rounds alternate which goes
first (the load of a shared machine drifts within a run); the last line sums them all.

    python scripts/bench_sweep.py [--maps 9] [--resolution 512] [--t-max 25] [--workers 0]
                                  [--rounds 2]
"""

import argparse
import contextlib
import shutil
import sys
import tempfile
import time
from dataclasses import astuple, dataclass
from pathlib import Path

from pipeline.compute import local_cluster, run_job
from pipeline.compute.sweeps import run_sweep
from pipeline.config import load_job
from pipeline.sweep_maps import map_jobs
from pipeline.sweep_settings import SweepRange


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", type=int, default=9)
    parser.add_argument("--resolution", type=int, default=512)
    parser.add_argument("--t-max", type=float, default=25.0)
    parser.add_argument("--workers", type=int, default=0, help="0: in this process")
    parser.add_argument("--rounds", type=int, default=2)
    options = parser.parse_args()
    base = load_job(Path(__file__).parents[1] / "configs" / "sweep-mass-ratio.yaml")
    folder = Path(tempfile.mkdtemp(prefix="bench-sweep-"))
    n = options.resolution
    grid = base.grid.model_copy(update={"resolution": (n, n), "tile": (min(n, 128),) * 2})
    flip = base.flip.model_copy(update={"t_max": options.t_max})
    masses = SweepRange.model_validate(
        {"from": 0.25, "to": 4.0, "count": options.maps, "spacing": "log"}
    ).values()
    sweep = base.model_copy(
        update={
            "grid": grid,
            "flip": flip,
            "store": folder / "sweep.zarr",
            "sweep": {"physics.mass2": masses},
        }
    )
    try:
        with contextlib.ExitStack() as stack:
            client = None
            if options.workers:
                cluster = stack.enter_context(local_cluster(options.workers))
                client = stack.enter_context(cluster.get_client())
            warm = base.model_copy(
                update={"grid": grid, "flip": flip.model_copy(update={"t_max": 1.0})}
            )
            run_job(warm.model_copy(update={"sweep": None, "store": folder / "warm.zarr"}), client)
            where = "in this process" if client is None else f"{options.workers} workers"
            print(f"{options.maps} maps at {n} x {n}, t_max {options.t_max:g} s, {where}")
            totals = {"alone": Measure(), "sweep": Measure()}
            for round_ in range(options.rounds):
                # Alternate which goes first: a shared machine's load drifts within a run.
                stores = folder / f"round-{round_}"
                order = ("alone", "sweep") if round_ % 2 == 0 else ("sweep", "alone")
                measured = {what: _measure(what, sweep, stores, client) for what in order}
                for what, measure in measured.items():
                    totals[what] = totals[what] + measure
                print(f"round {round_ + 1} ({' then '.join(order)}): " + _ratios(measured))
                _check_slices(stores, options.maps)
        print("all rounds: " + _ratios(totals))
    finally:
        shutil.rmtree(folder, ignore_errors=True)


@dataclass(frozen=True)
class Measure:
    """Seconds: in the kernel (the tasks' own count), wall, and this process's CPU."""

    kernel_s: float = 0.0
    wall_s: float = 0.0
    cpu_s: float = 0.0

    def __add__(self, other: "Measure") -> "Measure":
        return Measure(*(a + b for a, b in zip(astuple(self), astuple(other), strict=True)))


def _measure(what: str, sweep, stores: Path, client) -> Measure:
    cpu = time.process_time()
    if what == "alone":
        runs = [
            run_job(map_job.model_copy(update={"store": stores / f"alone-{i[0]}.zarr"}), client)
            for i, map_job in map_jobs(sweep)
        ]
    else:
        runs = [run_sweep(sweep.model_copy(update={"store": stores / "sweep.zarr"}), client)]
    return Measure(
        kernel_s=sum(r.kernel_s for r in runs),
        wall_s=sum(r.wall_s for r in runs),
        cpu_s=time.process_time() - cpu,
    )


def _ratios(measured: dict[str, Measure]) -> str:
    alone, swept = measured["alone"], measured["sweep"]
    cpu = (
        f", CPU {alone.cpu_s:.2f} -> {swept.cpu_s:.2f} s ({swept.cpu_s / alone.cpu_s:.3f})"
        if alone.cpu_s > 1
        else ""
    )
    return (
        f"standalone -> sweep: kernel {alone.kernel_s:.2f} -> {swept.kernel_s:.2f} s "
        f"({swept.kernel_s / alone.kernel_s:.3f}), wall {alone.wall_s:.2f} -> "
        f"{swept.wall_s:.2f} s ({swept.wall_s / alone.wall_s:.3f}){cpu}"
    )


def _check_slices(folder: Path, maps: int) -> None:
    import xarray as xr

    sweep = xr.open_zarr(folder / "sweep.zarr")
    for k in range(maps):
        one = xr.open_zarr(folder / f"alone-{k}.zarr")
        for name in ("flip_time", "status", "horizon"):
            if sweep[name].isel(mass2=k).values.tobytes() != one[name].values.tobytes():
                sys.exit(f"map {k}: {name} differs from its standalone job")
    print(f"  every slice equals its standalone job byte for byte ({maps} maps)")


if __name__ == "__main__":
    main()
