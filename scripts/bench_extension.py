"""Extension against a fresh run: T -> 2T by extension versus a fresh run to 2T, in one run.

On a square sub-grid of the seed's map (the seed job at --resolution, default 1024 x 1024), it
runs the job to T (default 25 s), extends it to 2T, and runs a fresh job to 2T into another
store; prints both wall times (LocalCluster start-up excluded: one cluster serves all three),
their ratio, the bytes the saved states add to the store, and checks the two stores are equal.

    python scripts/bench_extension.py [--resolution 1024] [--t-max 25] [--workers 2]
"""

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from conftest import chunk_bytes  # noqa: E402

from pipeline.compute import extend_job, local_cluster, run_job  # noqa: E402
from pipeline.config import load_job  # noqa: E402


def folder_bytes(path: Path) -> int:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())


def timed(function, *args) -> float:
    start = time.perf_counter()
    function(*args)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--resolution", type=int, default=1024)
    parser.add_argument("--t-max", type=float, default=25.0)
    parser.add_argument("--workers", type=int, default=2)
    options = parser.parse_args()
    seed = load_job("configs/seed-10M.yaml")
    folder = Path(tempfile.mkdtemp(prefix="bench-extension-"))
    n = options.resolution
    grid = seed.grid.model_copy(update={"resolution": (n, n), "tile": (128, 128)})

    def job(name: str, t_max: float):
        flip = seed.flip.model_copy(update={"t_max": t_max})
        return seed.model_copy(update={"grid": grid, "flip": flip, "store": folder / name})

    short = job("extended.zarr", options.t_max)
    long = job("extended.zarr", 2 * options.t_max)
    fresh = job("fresh.zarr", 2 * options.t_max)
    try:
        with local_cluster(options.workers) as cluster, cluster.get_client() as client:
            run_job(job("warm.zarr", 1.0), client)  # compile and load the kernels everywhere
            t_short = timed(run_job, short, client)
            t_extend = timed(extend_job, short, long, client)
            t_fresh = timed(run_job, fresh, client)
        states = folder_bytes(folder / "extended.zarr" / "continuation")
        total = folder_bytes(folder / "extended.zarr")
        same = chunk_bytes(folder / "extended.zarr") == chunk_bytes(folder / "fresh.zarr")
        print(f"seed sub-grid {n} x {n}, {options.workers} workers, T = {options.t_max:g} s")
        print(f"  run to T:                  {t_short:8.2f} s")
        print(f"  extension T -> 2T:         {t_extend:8.2f} s")
        print(f"  fresh run to 2T:           {t_fresh:8.2f} s")
        ratio = t_fresh / t_extend
        print(f"  extension / fresh:         {t_extend / t_fresh:8.3f}  ({ratio:.1f}x less)")
        print(f"  (run to T + extension) / fresh: {(t_short + t_extend) / t_fresh:.3f}")
        print(f"  saved states: {states / 1e6:.2f} MB of the store's {total / 1e6:.2f} MB")
        print(f"  extended store equals the fresh one byte for byte: {same}")
    finally:
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
