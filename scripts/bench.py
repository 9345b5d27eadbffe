"""End-to-end benchmark: a job from command start to a complete store, on a LocalCluster.

Prints the wall time from process start (imports and cluster start-up included) to a complete
store, grid points/s, the kernel's share of worker time against everything else, each worker's
peak memory, and, in the same run on a random sample of the same grid, the points/s of a plain
per-point numba loop and of scipy's DOP853 per core, as ratios. The store is made afresh.

    python scripts/bench.py configs/seed-10M.yaml [--workers 2] [--sample 2000]

With --s3 the same job then runs again into an S3 store on a real S3-compatible server (moto,
on 127.0.0.1) in the same run, and the ratio of the two task phases is printed.
"""

import argparse
import resource
import shutil
import sys
import time
from pathlib import Path

import psutil

STARTED = psutil.Process().create_time()

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import numpy as np  # noqa: E402
from distributed import Client  # noqa: E402
from naive import loop_flip_times, scipy_flip  # noqa: E402

from pipeline.cli.progress import JobProgress  # noqa: E402
from pipeline.compute import local_cluster, run_job  # noqa: E402
from pipeline.config import load_job  # noqa: E402
from pipeline.tiling import centres  # noqa: E402


def peak_rss_mb() -> float:
    """This process's peak resident memory in MB (ru_maxrss is in KiB on Linux)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def sample_points(job, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """n random cells of the job's grid (their exact centres)."""
    n_rows, n_cols = job.grid.shape
    rng = np.random.default_rng(seed)
    cols = rng.integers(0, n_cols, n)
    rows = rng.integers(0, n_rows, n)
    t1 = centres(job.grid.theta1, n_cols, 0, n_cols)
    t2 = centres(job.grid.theta2, n_rows, 0, n_rows)
    return t1[cols], t2[rows]


def baselines(job, n: int, n_scipy: int) -> dict[str, float]:
    """Single-core points/s of the plain per-point loop and of scipy on a sample of the grid."""
    kw = job.kernel_kwargs()
    a, b = sample_points(job, n)
    coeffs = kw["physics"].coefficients()
    watch1 = kw["pendulum"] in ("first", "either")
    watch2 = kw["pendulum"] in ("second", "either")
    rtol, atol = kw["rtol"], kw["atol"]
    args = (coeffs, kw["t_max"], watch1, watch2, kw["flip_angle"], rtol, atol)
    loop_flip_times(a[:2], b[:2], *args)  # compile outside the timing
    t0 = time.process_time()
    loop_flip_times(a, b, *args)
    loop = n / (time.process_time() - t0)
    watch = tuple(i for i, w in ((0, watch1), (1, watch2)) if w)
    t0 = time.process_time()
    for x, y in zip(a[:n_scipy], b[:n_scipy], strict=True):
        scipy_flip(x, y, coeffs, kw["t_max"], watch, kw["flip_angle"], rtol, atol, np.inf)
    return {"plain loop": loop, "scipy": n_scipy / (time.process_time() - t0)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("config", type=Path)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--sample", type=int, default=2000, help="points for the plain loop")
    parser.add_argument("--scipy", type=int, default=40, help="points for scipy")
    parser.add_argument("--store", type=Path, default=None, help="store path (default: job's)")
    parser.add_argument("--s3", action="store_true", help="also run into an S3 store (moto)")
    args = parser.parse_args()
    job = load_job(args.config)
    if args.store is not None:
        job = job.model_copy(update={"store": args.store.resolve()})
    shutil.rmtree(job.store, ignore_errors=True)

    t_cluster = time.time()
    with local_cluster(args.workers) as cluster, Client(cluster) as client:
        cluster_s = time.time() - t_cluster
        summary = run_job(job, client, JobProgress(job.store.name))
        wall_s = time.time() - STARTED
        peaks = client.run(peak_rss_mb)
    points = job.grid.shape[0] * job.grid.shape[1]
    other_s = summary.capacity_s - summary.kernel_s
    rate = points / wall_s
    print(f"job {args.config} -> {job.store}: {points:,} grid points on {args.workers} workers")
    print(f"  wall time, command start to complete store: {wall_s:7.1f} s")
    print(f"    of which cluster start-up {cluster_s:.1f} s, tasks {summary.wall_s:.1f} s")
    per_core = points / summary.wall_s / args.workers
    share = summary.kernel_share
    print(f"  grid points/s: {rate:,.0f} (whole command); {per_core:,.0f} per worker (tasks)")
    print(f"  worker time in the kernel {summary.kernel_s:.1f} s ({100 * share:.1f} %), "
          f"everything else {other_s:.1f} s ({100 * (1 - share):.1f} %)")  # fmt: skip
    for address, mb in sorted(peaks.items()):
        print(f"  peak memory of worker {address}: {mb:,.0f} MB")
    base = baselines(job, args.sample, args.scipy)
    sizes = {"plain loop": args.sample, "scipy": args.scipy}
    for name, value in base.items():
        print(f"  {name} on {sizes[name]} sampled points: {value:,.0f} points/s per core; "
              f"pipeline per core is {per_core / value:,.0f}x")  # fmt: skip
    if args.s3:
        compare_s3(job, args.workers, cluster_s + summary.wall_s)


def compare_s3(job, workers: int, local_s: float) -> None:
    """The same job into s3://bench/<name> on moto; prints the ratio to the local run."""
    import logging
    import os

    import boto3
    from moto.server import ThreadedMotoServer

    logging.getLogger("werkzeug").setLevel(logging.ERROR)
    server = ThreadedMotoServer(ip_address="127.0.0.1", port=0, verbose=False)
    server.start()
    host, port = server.get_host_and_port()
    os.environ.update(
        AWS_ACCESS_KEY_ID="bench", AWS_SECRET_ACCESS_KEY="bench", AWS_REGION="us-east-1",
        AWS_DEFAULT_REGION="us-east-1", AWS_ENDPOINT_URL=f"http://{host}:{port}",
        AWS_ALLOW_HTTP="true",
    )  # fmt: skip
    boto3.client("s3").create_bucket(Bucket="bench")
    remote = job.model_copy(update={"store": f"s3://bench/{Path(str(job.store)).name}"})
    try:
        start = time.time()
        with local_cluster(workers) as cluster, Client(cluster) as client:
            summary = run_job(remote, client, JobProgress("s3"))
        s3_s = time.time() - start
    finally:
        server.stop()
    print(f"  the same job into {remote.store} (moto on 127.0.0.1): {s3_s:.1f} s "
          f"(tasks {summary.wall_s:.1f} s) against {local_s:.1f} s into a folder: "
          f"{s3_s / local_s:.2f}x")  # fmt: skip


if __name__ == "__main__":
    main()
