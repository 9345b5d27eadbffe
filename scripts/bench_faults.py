"""What the fault-injecting proxy (tests/faults.py) costs, and what each fault costs a run.

A 128 x 128 job (tile 16) into a real S3-compatible server (moto) on 127.0.0.1: direct, through
the proxy with no faults, then through it with each fault of the tests, in alternation over
`--repeats` rounds so that the machine's drift hits every variant alike. Prints the median
wall time of each and its ratio to the direct run, and checks every store's bytes against the
direct one's. Each run is a `dpfractal run` process of its own, so that the proxy and the
S3 server (threads of this process) do not share an interpreter lock with the driver.

    .venv/bin/python scripts/bench_faults.py --repeats 3
    .venv/bin/python scripts/bench_faults.py --repeats 5 --variants direct,proxy
"""

from __future__ import annotations

import argparse
import logging
import os
import statistics
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import obstore
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from faults import FaultProxy, Faults  # noqa: E402

DPFRACTAL = Path(sys.executable).with_name("dpfractal")

VARIANTS = {
    "direct": None,
    "proxy": {},
    "503 SlowDown on 10 %": {"slowdown": 0.10},
    "reset mid-body on 5 %": {"reset": 0.05},
    "0.5-2 s latency on 5 %": {"latency": 0.05},
    "lost PUT answer on 5 %": {"ambiguous_put": 0.05},
}


def _objects(endpoint: str, bucket: str, prefix: str) -> dict[str, bytes]:
    store = obstore.store.from_url(
        f"s3://{bucket}/{prefix}",
        config={"endpoint": endpoint},
        client_options={"allow_http": True},
    )
    keys = [meta["path"] for page in obstore.list(store, chunk_size=1000) for meta in page]
    return {k: bytes(obstore.get(store, k).bytes()) for k in keys if "/c/" in k}


def main_(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--resolution", type=int, default=128)
    parser.add_argument(
        "--variants",
        default=",".join(VARIANTS),
        help=f"comma-separated, from: {', '.join(VARIANTS)} (direct always runs)",
    )
    args = parser.parse_args(argv)
    chosen = {"direct"} | {name.strip() for name in args.variants.split(",")}
    if unknown := chosen - set(VARIANTS):
        parser.error(f"unknown variants: {', '.join(sorted(unknown))}")
    variants = {name: faults for name, faults in VARIANTS.items() if name in chosen}

    import boto3
    from moto.server import ThreadedMotoServer

    logging.getLogger("werkzeug").setLevel(logging.ERROR)
    server = ThreadedMotoServer(ip_address="127.0.0.1", port=0, verbose=False)
    server.start()
    host, port = server.get_host_and_port()
    moto = f"http://{host}:{port}"
    os.environ.update(
        AWS_ACCESS_KEY_ID="bench",
        AWS_SECRET_ACCESS_KEY="bench",
        AWS_REGION="us-east-1",
        AWS_ALLOW_HTTP="true",
    )
    bucket = f"bench-{uuid.uuid4().hex[:8]}"
    boto3.client("s3", endpoint_url=moto).create_bucket(Bucket=bucket)
    folder = Path(tempfile.mkdtemp(prefix="bench-faults-"))
    times: dict[str, list[float]] = {name: [] for name in variants}
    reference: dict[str, bytes] | None = None
    for round_ in range(args.repeats):
        for name, faults in variants.items():
            prefix = f"r{round_}-{len(times[name])}-{uuid.uuid4().hex[:6]}.zarr"
            config = folder / f"{prefix}.yaml"
            job = {
                "physics": {"model": "point"},
                "flip": {"t_max": 3.0},
                "grid": {
                    "theta1": ["-pi", "pi"],
                    "theta2": ["-pi", "pi"],
                    "resolution": [args.resolution, args.resolution],
                    "tile": 16,
                },
                "store": f"s3://{bucket}/{prefix}",
                "store_options": {"timeout": "2s"},
                "cluster": {"workers": 0},
            }
            config.write_text(yaml.safe_dump(job))
            proxy = None if faults is None else FaultProxy(moto, Faults(**faults, seed=round_))
            if proxy is not None:
                proxy.__enter__()
            env = os.environ | {"AWS_ENDPOINT_URL": moto if proxy is None else proxy.endpoint}
            start = time.perf_counter()
            subprocess.run(
                [str(DPFRACTAL), "run", str(config)], env=env, stdout=subprocess.DEVNULL, check=True
            )
            times[name].append(time.perf_counter() - start)
            if proxy is not None:
                proxy.__exit__(None, None, None)
            stored = _objects(moto, bucket, prefix)
            if reference is None:
                reference = stored
            assert stored == reference, f"{name}: bytes differ from the direct run"
    direct = statistics.median(times["direct"])
    print(f"\n{args.resolution}^2 job, tile 16, into moto; {args.repeats} rounds, medians:")
    print(f"  (a `dpfractal run` process each; CPU: {_cpu()})")
    for name, values in times.items():
        median = statistics.median(values)
        print(f"  {name:26s} {median:6.2f} s   x{median / direct:5.2f}")
    server.stop()


def _cpu() -> str:
    lscpu = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    names = [line.split(":", 1)[1].strip() for line in lscpu.splitlines() if "Model name" in line]
    return names[0] if names else "unknown"


if __name__ == "__main__":
    main_()
