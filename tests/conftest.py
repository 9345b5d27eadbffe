"""Shared fixtures: tiny job configs, stores under tmp_path, a real dask cluster on 127.0.0.1."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
import zarr

DASK = Path(sys.executable).with_name("dask")


def tiny_config(store: Path | str, **sections: Any) -> dict[str, Any]:
    """A small, fast job (32 x 32 over [-pi, pi]^2, t_max 3 s); keyword sections replace parts."""
    config: dict[str, Any] = {
        "physics": {"model": "point", "g": 9.81, "length": 1.0, "mass": 1.0},
        "flip": {"pendulum": "second", "angle": "pi", "t_max": 3.0},
        "grid": {"theta1": ["-pi", "pi"], "theta2": ["-pi", "pi"], "resolution": [32, 32]},
        "store": str(store),
        "cluster": {"workers": 0},
    }
    config["grid"]["tile"] = 8
    for section, value in sections.items():
        if isinstance(value, dict) and isinstance(config.get(section), dict):
            config[section] = config[section] | value
        else:
            config[section] = value
    return config


@pytest.fixture
def write_config(tmp_path: Path) -> Callable[..., Path]:
    """Write a tiny job's YAML under tmp_path: write_config(name="job", **sections) -> path."""

    def write(name: str = "job", **sections: Any) -> Path:
        sections.setdefault("store", f"{name}.zarr")
        config = tiny_config(**sections)
        path = tmp_path / f"{name}.yaml"
        path.write_text(yaml.safe_dump(config, sort_keys=False))
        return path

    return write


def store_arrays(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(flip_time, status) of a store, read fresh."""
    group = zarr.open_group(path, mode="r")
    return np.asarray(group["flip_time"][:]), np.asarray(group["status"][:])


def chunk_bytes(path: Path) -> dict[str, bytes]:
    """Every data chunk file of the per-cell arrays (flip_time, status, horizon, the saved
    states, ...), by relative path: the stored bytes."""
    files = {}
    for file in sorted(path.rglob("*")):
        key = str(file.relative_to(path))
        if file.is_file() and _is_cell_chunk(key) and not file.name.endswith(".partial"):
            files[key] = file.read_bytes()
    return files


def _is_cell_chunk(key: str) -> bool:
    # A data chunk of an array other than the coordinates: ARRAY/c/ROW/COL.
    return "/c/" in key and key.split("/")[0] not in ("theta1", "theta2")


def wait_for(condition: Callable[[], bool], timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise TimeoutError(f"gave up waiting for {what} after {timeout} s")
        time.sleep(0.005)


class DaskCluster:
    """A scheduler and workers started with the `dask` command, each its own process."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.scheduler_file = folder / "scheduler.json"
        self.processes: list[subprocess.Popen[bytes]] = []
        self.workers: list[subprocess.Popen[bytes]] = []
        self._start(
            "scheduler",
            "--host",
            "127.0.0.1",
            "--port",
            "0",
            "--no-dashboard",
            "--dashboard-address",
            "127.0.0.1:0",  # its HTTP routes run even without a dashboard; keep off port 8787
            "--scheduler-file",
            str(self.scheduler_file),
        )
        try:
            # The scheduler writes its file non-atomically: wait until it parses.
            wait_for(self._scheduler_address, 30, "the dask scheduler")
            self.address = self._scheduler_address()
        except BaseException:
            self.close()  # never leave an unwaited scheduler process behind
            raise

    def _scheduler_address(self) -> str | None:
        try:
            return json.loads(self.scheduler_file.read_text())["address"]
        except (FileNotFoundError, json.JSONDecodeError, KeyError):
            return None

    def _start(self, *args: str, env: dict[str, str] | None = None) -> subprocess.Popen[bytes]:
        log = open(self.folder / f"{args[0]}-{len(self.processes)}.log", "wb")  # noqa: SIM115
        process = subprocess.Popen(
            [str(DASK), *args],
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            env=None if env is None else os.environ | env,
        )
        log.close()
        self.processes.append(process)
        return process

    def add_worker(
        self, *options: str, nanny: bool = False, env: dict[str, str] | None = None
    ) -> subprocess.Popen[bytes]:
        """Start one single-threaded worker, by default without a nanny, so that SIGKILL
        really ends it; `options` go to `dask worker` as they are.
        """
        worker = self._start(
            "worker",
            "--scheduler-file",
            str(self.scheduler_file),
            "--nthreads",
            "1",
            "--nanny" if nanny else "--no-nanny",
            "--no-dashboard",
            "--host",
            "127.0.0.1",
            *options,
            env=env,
        )
        self.workers.append(worker)
        return worker

    def log(self, process: subprocess.Popen[bytes]) -> str:
        """What one of the cluster's processes has written so far."""
        index = self.processes.index(process)
        (path,) = self.folder.glob(f"*-{index}.log")
        return path.read_text(errors="replace")

    def wait_for_workers(self, n: int, timeout: float = 60) -> None:
        from distributed import Client

        with Client(self.address, timeout=timeout) as client:
            client.wait_for_workers(n, timeout=timeout)

    def close(self) -> None:
        # SIGKILL: a graceful close makes workers wait on a scheduler that is closing too.
        for process in self.processes:
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGKILL)
            process.wait()


@pytest.fixture
def dask_cluster(tmp_path: Path) -> Iterator[DaskCluster]:
    """A real dask scheduler on 127.0.0.1 with two single-threaded worker processes."""
    cluster = DaskCluster(tmp_path)
    try:
        cluster.add_worker()
        cluster.add_worker()
        cluster.wait_for_workers(2)
        yield cluster
    finally:
        cluster.close()


class S3:
    """A bucket of its own on a real S3-compatible server (moto) on 127.0.0.1."""

    SECRET = "dpfractal-test-secret-3f9a1c"  # grep for it: it must never land anywhere

    def __init__(self, endpoint: str, bucket: str) -> None:
        self.endpoint = endpoint
        self.bucket = bucket

    def url(self, path: str) -> str:
        return f"s3://{self.bucket}/{path}"

    def store(self, path: str = "") -> Any:
        import obstore

        # The server itself, whatever AWS_ENDPOINT_URL says: a test's own look at the bucket
        # never goes through the fault proxy that dpfractal's requests may be sent through.
        url = self.url(path) if path else f"s3://{self.bucket}"
        return obstore.store.from_url(url, endpoint=self.endpoint)

    def objects(self, prefix: str = "") -> dict[str, bytes]:
        """Every object under a prefix, by key relative to it."""
        import obstore

        store = self.store(prefix)
        keys = [meta["path"] for page in obstore.list(store, chunk_size=1000) for meta in page]
        return {key: bytes(obstore.get(store, key).bytes()) for key in keys}

    def chunk_bytes(self, path: str) -> dict[str, bytes]:
        """What conftest.chunk_bytes gives for a local store: the data chunks, by key."""
        return {key: data for key, data in self.objects(path).items() if _is_cell_chunk(key)}

    def storage_options(self) -> dict[str, Any]:
        """fsspec/s3fs options, as a notebook user writes them."""
        return {"endpoint_url": self.endpoint, "key": "testing-key", "secret": self.SECRET}


@pytest.fixture(scope="session")
def moto_endpoint() -> Iterator[str]:
    """A real S3-compatible server (moto's ThreadedMotoServer) on 127.0.0.1, a free port."""
    import logging

    from moto.server import ThreadedMotoServer

    logging.getLogger("werkzeug").setLevel(logging.ERROR)  # no request log on the terminal
    server = ThreadedMotoServer(ip_address="127.0.0.1", port=0, verbose=False)
    # start() waits without a timeout for a server thread that may have died: bound it.
    starting = threading.Thread(target=server.start, daemon=True)
    starting.start()
    starting.join(60)
    if starting.is_alive():
        pytest.fail("moto's S3 server did not start within 60 s", pytrace=False)
    host, port = server.get_host_and_port()
    try:
        yield f"http://{host}:{port}"
    finally:
        server.stop()


@pytest.fixture
def s3(moto_endpoint: str, monkeypatch: pytest.MonkeyPatch) -> S3:
    """A fresh bucket, and the environment every S3 client here (obstore, s3fs) reads."""
    import uuid

    import boto3

    monkeypatch.setenv("AWS_ACCESS_KEY_ID", "testing-key")
    monkeypatch.setenv("AWS_SECRET_ACCESS_KEY", S3.SECRET)
    monkeypatch.setenv("AWS_REGION", "us-east-1")
    monkeypatch.setenv("AWS_DEFAULT_REGION", "us-east-1")
    monkeypatch.setenv("AWS_ENDPOINT_URL", moto_endpoint)
    monkeypatch.setenv("AWS_ALLOW_HTTP", "true")
    bucket = f"maps-{uuid.uuid4().hex[:12]}"
    boto3.client("s3", endpoint_url=moto_endpoint).create_bucket(Bucket=bucket)
    return S3(moto_endpoint, bucket)
