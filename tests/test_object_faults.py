"""An object store that misbehaves: throttling, resets mid-body, latency, lost answers to writes,
outages, and hosts whose clocks disagree. Through a fault-injecting proxy (tests/faults.py) in
front of the real S3 server, every run ends with the bytes of a fault-free run.
"""

from __future__ import annotations

import os
import random
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import obstore
import pytest
import yaml
from conftest import S3, chunk_bytes, tiny_config, wait_for
from faults import FaultProxy, Faults
from http_messages import Wire, parse_head, read_body

from pipeline.cli import main
from pipeline.pictures import open_map
from pipeline.store import open_store
from pipeline.store.retries import RetryPolicy, is_transient, one_line

GRID = {"resolution": [32, 24], "tile": 8}
DPFRACTAL = Path(sys.executable).with_name("dpfractal")
# A short request timeout, so that a write whose answer is lost is sent again within seconds.
QUICK = {"timeout": "2s"}


def _config(tmp_path: Path, store: str, name: str, **sections) -> Path:
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(tiny_config(store, **({"grid": GRID} | sections))))
    return path


@pytest.fixture
def proxy(s3: S3, monkeypatch: pytest.MonkeyPatch) -> Iterator[FaultProxy]:
    """The proxy in front of the bucket's server; dpfractal's S3 clients are pointed at it (the
    test's own looks, through conftest.S3, go to the server)."""
    with FaultProxy(s3.endpoint) as running:
        monkeypatch.setenv("AWS_ENDPOINT_URL", running.endpoint)
        yield running


@pytest.fixture
def reference(tmp_path: Path) -> Path:
    """The same job, fault-free, in a local store; then extended to t_max 5 s."""
    config = _config(tmp_path, str(tmp_path / "local.zarr"), "local")
    assert main(["run", str(config)]) == 0
    return tmp_path / "local.zarr"


# Each fault at a rate that hits a tiny job's few hundred requests many times.
FAULTS = {
    "slowdown": {"slowdown": 0.15},
    "reset": {"reset": 0.08},
    "latency": {"latency": 0.05, "latency_s": (0.3, 1.0)},
    "ambiguous_put": {"ambiguous_put": 0.08},
}


@pytest.mark.parametrize("kind", sorted(FAULTS))
def test_run_resume_verify_extend_and_reads_through_a_faulty_store_give_the_fault_free_bytes(
    kind: str,
    s3: S3,
    proxy: FaultProxy,
    reference: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    proxy.inject(Faults(**FAULTS[kind], seed=len(kind)))
    url = s3.url("faulty.zarr")
    config = _config(tmp_path, url, "faulty", store_options=QUICK)
    assert main(["run", str(config)]) == 0
    tiles = sorted(key for key in s3.objects("faulty.zarr") if key.startswith("status/c/"))
    obstore.delete(s3.store("faulty.zarr"), tiles[::3])  # a third of the tiles to do again
    assert main(["resume", url]) == 0
    assert main(["verify", url, "--recompute", "0.25"]) == 0
    faulty_map = open_map(url)["flip_time"].values  # the explorer's and render's read path
    assert main(["extend", url, "--t-max", "5", "--workers", "0"]) == 0
    hit = proxy.faults.counts[kind]
    assert hit > 0, f"no {kind} was injected"
    assert "Traceback" not in capsys.readouterr().err
    local = open_map(reference)["flip_time"].values
    np.testing.assert_array_equal(faulty_map, local)
    assert main(["extend", str(reference), "--t-max", "5", "--workers", "0"]) == 0
    assert s3.chunk_bytes("faulty.zarr") == chunk_bytes(reference)


def test_a_short_outage_is_ridden_out_and_a_long_one_is_one_line_exit_1_then_resumed(
    s3: S3,
    proxy: FaultProxy,
    reference: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    url = s3.url("outage.zarr")
    # A budget of 4 s: an outage of 1.5 s passes unseen, one of 60 s ends the run.
    options = QUICK | {"retry_timeout": "4s", "max_backoff": "0.5s"}
    config = _config(tmp_path, url, "outage", store_options=options)
    proxy.faults.outage(1.5)
    assert main(["run", str(config)]) == 0
    assert proxy.faults.counts["outage"] > 0
    assert s3.chunk_bytes("outage.zarr") == chunk_bytes(reference)
    tiles = sorted(key for key in s3.objects("outage.zarr") if key.startswith("status/c/"))
    obstore.delete(s3.store("outage.zarr"), tiles[::2])  # every other tile to do again
    capsys.readouterr()
    proxy.faults.outage(60, after=30)  # mid-way through the resume
    assert main(["resume", url]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert url in err and "failed" in err and "retry budget" in err
    assert "Debug" not in err and "source:" not in err
    proxy.faults.outage(0)
    kept = {key for key in s3.objects("outage.zarr") if key.startswith("status/c/")}
    assert set(tiles[1::2]) <= kept  # the finished tiles are still there
    assert main(["resume", url]) == 0
    assert s3.chunk_bytes("outage.zarr") == chunk_bytes(reference)


def test_storage_errors_read_as_one_line_and_only_passing_failures_are_retried() -> None:
    dump = (
        "Generic S3 error: Error getting list response body: HTTP error: request or response "
        'body error Debug source: Generic { store: "S3", source: ListResponseBody { source: '
        "HttpError { kind: Interrupted, source: reqwest::Error { kind: Body } } } }"
    )
    assert one_line(Exception(dump)) == (
        "Error getting list response body: request or response body error"
    )
    assert is_transient(Exception(dump))
    answer = Exception(
        "Generic S3 error: Error performing list request: Server returned non-2xx status code: "
        "404 Not Found: <Error><Code>NoSuchBucket</Code><Message>The bucket does not exist"
        "</Message></Error> Debug source: RetryErrorImpl { retries: 0, retry_timeout: 180s }"
    )
    assert one_line(answer) == "NoSuchBucket: The bucket does not exist"
    assert not is_transient(answer)  # an answer, though its dump names a timeout
    assert is_transient(Exception("Server returned non-2xx status code: 503 Service Unavailable"))
    assert is_transient(Exception("<Error><Code>SlowDown</Code></Error>"))
    assert not is_transient(FileNotFoundError("status/c/0/0"))
    policy = RetryPolicy.from_options({"retry_timeout": "1.5s", "max_retries": 4})
    assert (policy.retry_timeout, policy.max_retries) == (1.5, 4)
    delay = policy.delays()
    caps = [min(policy.max_backoff, policy.init_backoff * 2**n) for n in range(12)]
    waits = [delay(n) for n in range(12)]
    assert all(0 <= w <= cap for w, cap in zip(waits, caps, strict=True))
    assert len({round(w, 6) for w in waits}) > 6  # jittered, not a fixed ladder
    with pytest.raises(ValueError, match="store_options.retry_timeout"):
        RetryPolicy.from_options({"retry_timeout": "soon"})


def test_the_proxy_reads_each_body_as_it_is_framed_chunked_by_length_or_by_the_close() -> None:
    chunked = b"4\r\nWiki\r\n5;x=1\r\npedia\r\n0\r\nTrailer: t\r\n\r\n"
    messages = [
        (b"HTTP/1.1 200 OK\r\nTransfer-Encoding: chunked\r\nConnection: close\r\n\r\n", chunked),
        (b"HTTP/1.1 200 OK\r\nContent-Length: 5\r\n\r\n", b"hello"),
        (b"HTTP/1.0 200 OK\r\nServer: old\r\n\r\n", b"until the connection ends"),
    ]
    left, right = socket.socketpair()
    with left, right:
        right.settimeout(5)
        left.sendall(b"".join(head + body for head, body in messages))
        left.shutdown(socket.SHUT_WR)
        wire = Wire(right)
        heads = []
        for _, body in messages:
            heads.append(parse_head(wire.until(b"\r\n\r\n")))
            assert read_body(wire, heads[-1], has_body=True) == body
    assert heads[0].chunked and heads[0].close and heads[1].length == 5
    assert (
        heads[0].without(b"connection") == b"HTTP/1.1 200 OK\r\nTransfer-Encoding: chunked\r\n\r\n"
    )
    assert heads[2].without() == messages[2][0]


FAKETIME = shutil.which("faketime")


def _skewed(offset: str, *argv: str, **kwargs) -> subprocess.Popen[bytes]:
    """A process whose wall clock is `offset` (faketime's '+10m', '-10m') off this host's."""
    # The monotonic clock moves by the same offset, so intervals stay true (and Python's sleep,
    # an absolute wait on it, works; with FAKETIME_DONT_FAKE_MONOTONIC it fails with EINVAL).
    return subprocess.Popen([FAKETIME, "-f", offset, *argv], **kwargs)


@pytest.mark.skipif(FAKETIME is None, reason="needs Debian's faketime (.ci/run installs it)")
def test_drivers_whose_clocks_differ_by_minutes_neither_take_a_live_lease_nor_wait_on_a_dead_one(
    s3: S3, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("DPFRACTAL_LEASE_S", "4")
    # 288 tasks (about 10 s into moto): the first driver still holds its lease while the second,
    # skewed one starts and asks.
    grid = {"resolution": [96, 96], "tile": 4}
    flip = {"pendulum": "second", "angle": "pi", "t_max": 12.0}
    url = s3.url("clocks.zarr")
    config = _config(tmp_path, url, "clocks", grid=grid, flip=flip)
    first = subprocess.Popen([str(DPFRACTAL), "run", str(config)], stderr=subprocess.DEVNULL)
    try:
        wait_for(lambda: any("status/c/" in k for k in s3.objects("clocks.zarr")), 60, "a tile")
        # Ten minutes ahead, the first driver's lease looks long expired by the wall clock.
        ahead = _skewed("+10m", str(DPFRACTAL), "run", str(config), stderr=subprocess.PIPE)
        _, err = ahead.communicate(timeout=60)
        assert ahead.returncode == 2 and b"in use by another dpfractal driver" in err, err
    finally:
        os.kill(first.pid, signal.SIGKILL)
        first.wait()
    killed = time.monotonic()
    # Ten minutes behind, the dead driver's lease looks ten minutes from expiry.
    probe = (
        "import sys; from pipeline.store import open_store; "
        "sys.exit(open_store(sys.argv[1]).locked())"
    )
    while True:
        check = _skewed("-10m", sys.executable, "-c", probe, url)
        if check.wait(timeout=30) == 0:
            break
        assert time.monotonic() - killed < 4 + 6, "the dead driver's lease was waited on too long"
        time.sleep(0.3)
    behind = _skewed("-10m", str(DPFRACTAL), "run", str(config), stderr=subprocess.PIPE)
    _, err = behind.communicate(timeout=300)
    assert behind.returncode == 0, err
    assert open_store(url).exists()


@pytest.mark.slow
@pytest.mark.parametrize("kind", [*sorted(FAULTS), "outage"])
def test_ten_runs_under_each_fault_at_random_moments_end_with_the_fault_free_bytes(
    kind: str,
    s3: S3,
    proxy: FaultProxy,
    reference: Path,
    tmp_path: Path,
) -> None:
    expected = chunk_bytes(reference)
    for seed in range(10):
        draw = random.Random(seed)
        faults = Faults(**FAULTS.get(kind, {}), seed=seed)
        if kind == "outage":  # 0.5 to 6 s, starting anywhere in the first few hundred requests
            faults.outage(draw.uniform(0.5, 6.0), after=draw.randrange(300))
        proxy.inject(faults)
        url = s3.url(f"{kind}-{seed}.zarr")
        config = _config(tmp_path, url, f"{kind}-{seed}", store_options=QUICK)
        if main(["run", str(config)]) != 0:
            assert main(["resume", url]) == 0, f"seed {seed}: the one resume did not finish"
        assert s3.chunk_bytes(f"{kind}-{seed}.zarr") == expected, f"seed {seed}"
