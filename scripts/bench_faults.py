"""What the fault-injecting proxy (tests/faults.py) costs, and what each fault costs a run.

A 128 x 128 job (tile 16) into a real S3-compatible server (moto) on 127.0.0.1: direct, through
the proxy with no faults, then through it with each fault of the tests, over `--repeats` rounds
in alternating order so that the machine's drift hits every variant alike. Prints the median
wall time of each and its ratio to the direct run, and checks every store's bytes against the
direct one's. Each run is a `dpfractal run` process of its own, and moto by default another
(`--moto in-process` puts it in this one, as the tests have it), so that the proxy, a thread of
this process, shares an interpreter lock with neither. For a fault-free proxy run it also prints
the requests forwarded, the cost a request, and this process's CPU time a request (the proxy's
own, when moto has a process of its own). `--against REV` adds the proxy of a git revision (its
tests/faults.py), fault-free, to the same rounds.

    .venv/bin/python scripts/bench_faults.py --repeats 3
    .venv/bin/python scripts/bench_faults.py --repeats 5 --variants direct,proxy --against be669d2
"""

from __future__ import annotations

import argparse
import importlib.util
import logging
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Iterator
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


_MOTO = """
import logging, sys
from moto.server import ThreadedMotoServer
logging.getLogger("werkzeug").setLevel(logging.ERROR)
server = ThreadedMotoServer(ip_address="127.0.0.1", port=0, verbose=False)
server.start()
print("http://%s:%d" % server.get_host_and_port(), flush=True)
sys.stdin.read()  # until the benchmark closes it
"""


def _moto(in_process: bool) -> Iterator[str]:
    """moto's S3 server, in this process (as the tests have it) or in a process of its own;
    its endpoint."""
    if in_process:
        from moto.server import ThreadedMotoServer

        logging.getLogger("werkzeug").setLevel(logging.ERROR)
        server = ThreadedMotoServer(ip_address="127.0.0.1", port=0, verbose=False)
        server.start()
        try:
            host, port = server.get_host_and_port()
            yield f"http://{host}:{port}"
        finally:
            server.stop()
        return
    process = subprocess.Popen(
        [sys.executable, "-c", _MOTO], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    assert process.stdin is not None and process.stdout is not None
    try:
        yield process.stdout.readline().strip()
    finally:
        process.stdin.close()
        process.wait(timeout=30)


def _proxy_at(revision: str) -> type[FaultProxy]:
    """The FaultProxy class of tests/faults.py at a git revision."""
    root = Path(__file__).resolve().parents[1]
    source = subprocess.run(
        ["git", "-C", str(root), "show", f"{revision}:tests/faults.py"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    path = Path(tempfile.mkdtemp(prefix="bench-faults-proxy-")) / "faults_then.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location("faults_then", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module.FaultProxy


def main_(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--resolution", type=int, default=128)
    parser.add_argument(
        "--variants",
        default=",".join(VARIANTS),
        help=f"comma-separated, from: {', '.join(VARIANTS)} (direct always runs)",
    )
    parser.add_argument(
        "--moto",
        choices=["own-process", "in-process"],
        default="own-process",
        help="where the S3 server runs: by default in a process of its own, so that the proxy "
        "(a thread of this process) shares no interpreter lock with it; the tests have both "
        "in one process",
    )
    parser.add_argument("--against", metavar="REV", help="also the proxy at this git revision")
    args = parser.parse_args(argv)
    chosen = {"direct"} | {name.strip() for name in args.variants.split(",")}
    if unknown := chosen - set(VARIANTS):
        parser.error(f"unknown variants: {', '.join(sorted(unknown))}")
    variants = {name: faults for name, faults in VARIANTS.items() if name in chosen}
    proxies = dict.fromkeys(variants, FaultProxy)
    if args.against:
        then = f"proxy at {args.against}"
        variants[then], proxies[then] = {}, _proxy_at(args.against)

    import boto3

    moto_server = _moto(in_process=args.moto == "in-process")
    moto = next(moto_server)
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
    requests: list[int] = []
    # Fault-free proxies: this process's CPU time (user, system) a request, in ms.
    cpu: dict[str, list[tuple[float, float]]] = {n: [] for n, f in variants.items() if f == {}}
    for round_ in range(args.repeats):
        order = list(variants.items())
        for name, faults in order if round_ % 2 == 0 else order[::-1]:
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
            proxy = None if faults is None else proxies[name](moto, Faults(**faults, seed=round_))
            if proxy is not None:
                proxy.__enter__()
            env = os.environ | {"AWS_ENDPOINT_URL": moto if proxy is None else proxy.endpoint}
            before = resource.getrusage(resource.RUSAGE_SELF)
            start = time.perf_counter()
            subprocess.run(
                [str(DPFRACTAL), "run", str(config)], env=env, stdout=subprocess.DEVNULL, check=True
            )
            times[name].append(time.perf_counter() - start)
            after = resource.getrusage(resource.RUSAGE_SELF)
            if proxy is not None:
                proxy.__exit__(None, None, None)
                if name == "proxy":
                    requests.append(proxy.faults.requests)
                if name in cpu:
                    n = proxy.faults.requests / 1e3
                    user = (after.ru_utime - before.ru_utime) / n
                    cpu[name].append((user, (after.ru_stime - before.ru_stime) / n))
            stored = _objects(moto, bucket, prefix)
            if reference is None:
                reference = stored
            assert stored == reference, f"{name}: bytes differ from the direct run"
    direct = statistics.median(times["direct"])
    print(f"\n{args.resolution}^2 job, tile 16, into moto; {args.repeats} rounds, medians:")
    print(f"  (a `dpfractal run` process each; moto {args.moto}; CPU: {_cpu()})")
    for name, values in times.items():
        median = statistics.median(values)
        print(f"  {name:26s} {median:6.2f} s   x{median / direct:5.2f}")
    if requests and "proxy" in times:
        n = statistics.median(requests)
        extra = (statistics.median(times["proxy"]) - direct) / n * 1e3
        print(f"  the fault-free proxy run: {n:.0f} requests, {extra:+.2f} ms each")
    where = "the proxy" if args.moto == "own-process" else "the proxy and moto"
    for name, values in cpu.items():
        user, system = (statistics.median(v) for v in zip(*values, strict=True))
        print(f"  {name}: CPU of {where}, {user:.3f} ms user + {system:.3f} ms system a request")
    moto_server.close()


def _cpu() -> str:
    lscpu = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    names = [line.split(":", 1)[1].strip() for line in lscpu.splitlines() if "Model name" in line]
    return names[0] if names else "unknown"


if __name__ == "__main__":
    main_()
