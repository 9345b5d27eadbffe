"""Bookkeeping at a billion cells: status, planning and handing out tasks, local and on S3.

A 31,623 x 31,623 job (about 10^9 cells, 29,929 tiles of 183 x 183) whose store holds a few
thousand finished tiles: how long `dpfractal status` takes (command start to answer), how long
the driver takes to plan the job and hand every pending task to a scheduler, and the driver's
peak memory. With --s3 the store lives on a real S3-compatible server (moto) on 127.0.0.1.

    .venv/bin/python scripts/bench_bookkeeping.py --done 3000
    .venv/bin/python scripts/bench_bookkeeping.py --done 3000 --s3
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import zarr

import kernels
from pipeline.compute import local_cluster, plan_job
from pipeline.compute.scheduler import _task_key
from pipeline.compute.tasks import compute_task
from pipeline.config import load_job
from pipeline.store import create_store, job_store
from pipeline.tiling import plan_tiles


def _s3(bucket: str) -> object:
    import logging

    import boto3
    from moto.server import ThreadedMotoServer

    logging.getLogger("werkzeug").setLevel(logging.ERROR)
    server = ThreadedMotoServer(ip_address="127.0.0.1", port=0, verbose=False)
    server.start()
    host, port = server.get_host_and_port()
    os.environ.update(
        AWS_ACCESS_KEY_ID="bench",
        AWS_SECRET_ACCESS_KEY="bench",
        AWS_REGION="us-east-1",
        AWS_DEFAULT_REGION="us-east-1",
        AWS_ENDPOINT_URL=f"http://{host}:{port}",
        AWS_ALLOW_HTTP="true",
    )
    boto3.client("s3").create_bucket(Bucket=bucket)
    return server


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cells", type=int, default=31_623, help="cells along each axis")
    parser.add_argument("--tile", type=int, default=183)
    parser.add_argument("--done", type=int, default=3000, help="finished tiles in the store")
    parser.add_argument("--s3", action="store_true", help="the store on S3 (moto on loopback)")
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="dpfractal-bookkeeping-"))
    server = _s3("bench") if args.s3 else None
    store = "s3://bench/billion.zarr" if args.s3 else str(folder / "billion.zarr")
    job = load_job(
        {
            "physics": {"model": "point"},
            "flip": {"t_max": 25.0},
            "grid": {
                "theta1": ["-pi", "pi"],
                "theta2": ["-pi", "pi"],
                "resolution": [args.cells, args.cells],
                "tile": args.tile,
            },
            "store": store,
        }
    )
    try:
        start = time.perf_counter()
        create_store(job, kernels.KERNEL_VERSION)
        created_s = time.perf_counter() - start
        plan = plan_tiles(job.grid)
        status = zarr.open_array(job_store(job).zarr_root(), path="status", mode="r+")
        done = plan[:: max(1, len(plan) // args.done)][: args.done]

        def finish(tile: object) -> None:
            status[tile.rows, tile.cols] = np.ones(tile.shape, dtype=np.uint8)

        start = time.perf_counter()
        with ThreadPoolExecutor(8) as pool:
            list(pool.map(finish, done))
        marked_s = time.perf_counter() - start
        where = "S3 (moto on 127.0.0.1)" if args.s3 else "a local folder"
        size = f"{args.cells:,}^2 cells, {len(plan):,} tiles of {args.tile}^2"
        print(f"{size}, {len(done):,} done, on {where}")
        print(
            f"  store created in {created_s:.1f} s; {len(done):,} status chunks in {marked_s:.1f} s"
        )

        dpfractal = Path(sys.executable).with_name("dpfractal")
        start = time.perf_counter()
        answer = subprocess.run([str(dpfractal), "status", store], capture_output=True, text=True)
        status_s = time.perf_counter() - start
        tiles_line = next(line for line in answer.stdout.splitlines() if line.startswith("tiles:"))
        print(f"  dpfractal status (command start to answer): {status_s:.2f} s  [{tiles_line}]")

        from distributed import Client

        with local_cluster(1) as cluster, Client(cluster) as client:
            start = time.perf_counter()
            _, _, tasks = plan_job(job)
            planned_s = time.perf_counter() - start
            futures = client.map(
                compute_task, tasks, job=job, key=[_task_key(job, t) for t in tasks], pure=False
            )
            handed_s = time.perf_counter() - start
            client.cancel(futures)
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        handed = f"all handed to the scheduler after {handed_s:.2f} s"
        print(f"  planning {len(tasks):,} tasks: {planned_s:.2f} s; {handed}")
        print(f"  driver peak memory: {peak:,.0f} MB")
    finally:
        if server is not None:
            server.stop()
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
