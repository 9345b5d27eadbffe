"""Stores on object storage: a real S3-compatible server (moto) on 127.0.0.1, talked to over
HTTP by the same client code (obstore; s3fs for notebooks) that users run against AWS.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import obstore
import pytest
import xarray as xr
from conftest import S3, DaskCluster, chunk_bytes, tiny_config, wait_for

from pipeline.cli import main
from pipeline.config import load_job
from pipeline.store import StoreLocked, done_tiles, open_store
from pipeline.store.lease import CLOCK_KEY, LOCK_KEY, ServerClock
from pipeline.store.lease import take_lease as _take
from pipeline.store.objects import ObjectBackend
from pipeline.tiling import plan_tiles

GRID = {"resolution": [32, 24], "tile": 8}


def _config(tmp_path: Path, store: str, name: str = "job", **sections) -> Path:
    import yaml

    path = tmp_path / f"{name}.yaml"
    sections = {"grid": GRID} | sections  # tiny_config merges a section into its default
    path.write_text(yaml.safe_dump(tiny_config(store, **sections), sort_keys=False))
    return path


@pytest.fixture
def reference(tmp_path: Path) -> Path:
    config = _config(tmp_path, str(tmp_path / "local.zarr"), "local")
    assert main(["run", str(config)]) == 0
    return tmp_path / "local.zarr"


def test_run_resume_status_verify_on_s3_equal_a_local_store(
    s3: S3, tmp_path: Path, reference: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    url = s3.url("maps/seed.zarr")
    assert main(["run", str(_config(tmp_path, url))]) == 0
    assert s3.chunk_bytes("maps/seed.zarr") == chunk_bytes(reference)
    # Lose two tiles' status, as a killed driver would leave them, and resume from the URL.
    store = s3.store("maps/seed.zarr")
    obstore.delete(store, ["status/c/0/1", "status/c/2/2"])
    job = load_job(_config(tmp_path, url))
    assert len(done_tiles(open_store(url), plan_tiles(job.grid))) == 10
    capsys.readouterr()
    assert main(["status", url]) == 0
    assert "tiles: 10 / 12 done" in capsys.readouterr().out
    assert main(["resume", url]) == 0
    assert s3.chunk_bytes("maps/seed.zarr") == chunk_bytes(reference)
    assert main(["verify", url, "--recompute", "0.5"]) == 0
    capsys.readouterr()
    assert main(["status", url]) == 0
    out = capsys.readouterr().out
    assert "state: complete" in out and "12 tiles intact" in out


def test_a_notebook_opens_it_as_pangeo_users_write_it(
    s3: S3, tmp_path: Path, reference: Path
) -> None:
    url = s3.url("seed.zarr")
    assert main(["run", str(_config(tmp_path, url))]) == 0
    remote = xr.open_zarr(url, storage_options=s3.storage_options())
    local = xr.open_zarr(reference)
    assert remote.attrs["result_hash"] == local.attrs["result_hash"]
    np.testing.assert_array_equal(remote["flip_time"].values, local["flip_time"].values)


def test_pictures_and_zoom_work_on_s3(
    s3: S3, tmp_path: Path, reference: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    url = s3.url("seed.zarr")
    config = _config(tmp_path, url, zooms={"bud": {"theta1": [1.1, 2.2], "theta2": [0.8, 1.7]}})
    assert main(["run", str(config)]) == 0
    remote, local = tmp_path / "remote", tmp_path / "local-renders"
    assert main(["render", url, "--out", str(remote), "--size", "16"]) == 0
    assert main(["render", str(reference), "--out", str(local), "--size", "16"]) == 0
    for picture in ("seed-log-16x12.png", "seed-log-32x24.png"):
        name = picture.replace("seed", "local")
        assert (remote / picture).read_bytes() == (local / name).read_bytes()
    assert main(["pyramid", url, "--tiles", "--out", str(remote)]) == 0
    assert main(["evolution", url, "--frames", "3", "--out", str(remote)]) == 0
    assert (remote / "seed-evolution-log.mp4").is_file()
    assert main(["zoom", url, "bud", "--resolution", "12", "--out", str(remote)]) == 0
    assert any(key.startswith("seed-bud-12.zarr/status/c/") for key in s3.objects())
    assert list(remote.glob("seed-bud-12-log-12x10.png"))


def test_credentials_never_land_in_the_store_the_output_or_a_task_key(
    s3: S3, tmp_path: Path, capfd: pytest.CaptureFixture[str], monkeypatch
) -> None:
    monkeypatch.delenv("AWS_SECRET_ACCESS_KEY")  # only the job's store_options hold it
    options = {"aws_secret_access_key": S3.SECRET, "aws_access_key_id": "testing-key"}
    url = s3.url("secret.zarr")
    config = _config(tmp_path, url, store_options=options, cluster={"workers": 1})
    assert main(["run", str(config)]) == 0
    assert main(["verify", url, "--recompute", "1"]) == 2  # no credentials in the environment
    captured = capfd.readouterr()
    assert "Missing SecretAccessKey" in captured.err
    monkeypatch.setenv("AWS_SECRET_ACCESS_KEY", S3.SECRET)  # for this test's own look inside
    for name, data in s3.objects().items():
        assert S3.SECRET.encode() not in data, name
        assert S3.SECRET not in name
    assert S3.SECRET not in captured.out + captured.err
    saved = json.loads(s3.objects()["secret.zarr/zarr.json"])["attributes"]["config"]
    assert saved["store_options"] == {}  # both keys are credentials
    from pipeline.compute.scheduler import task_key_prefix

    assert S3.SECRET not in task_key_prefix(load_job(config))


def test_the_lease_lock_lets_exactly_one_driver_in(s3: S3) -> None:
    backend = open_store(s3.url("locked.zarr"))
    assert isinstance(backend, ObjectBackend)
    store = s3.store("locked.zarr.lock")
    # The server honours If-None-Match: a second create is refused (HTTP 412), else no lock.
    obstore.put(store, "probe", b"1", mode="create")
    with pytest.raises(obstore.exceptions.AlreadyExistsError):
        obstore.put(store, "probe", b"2", mode="create")
    with backend.lock(wait_s=0):
        assert backend.locked()
        with pytest.raises(StoreLocked, match=r"in use by another dpfractal driver .* expires at"):
            with backend.lock(wait_s=0):
                pass
    assert not backend.locked()
    # Racing for the store: exactly one of several drivers wins.
    barrier, wins = threading.Barrier(6), []

    def race() -> None:
        barrier.wait()
        tag, _ = _take(store, f"driver-{threading.get_ident()}")
        wins.append(tag is not None)

    threads = [threading.Thread(target=race) for _ in range(6)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert sorted(wins) == [False] * 5 + [True]


@pytest.mark.parametrize("lease", [b"{torn", b"[]", b'{"expires": "soon"}'])
def test_a_torn_or_foreign_lease_is_taken_over(s3: S3, lease: bytes) -> None:
    store = s3.store("torn.zarr.lock")
    obstore.put(store, LOCK_KEY, lease, mode="create")
    backend = open_store(s3.url("torn.zarr"))
    with backend.lock(wait_s=0):
        assert backend.locked()
    assert not backend.locked()  # released: written expired, on its ETag


def test_a_driver_waiting_on_a_live_lease_probes_the_store_clock_once(s3: S3) -> None:
    store = s3.store("waited.zarr.lock")
    assert _take(store, "holder")[0] is not None
    clock = ServerClock(store)
    assert _take(store, "waiter", clock)[0] is None  # live: the first poll probes the clock
    probed = obstore.head(store, CLOCK_KEY)["last_modified"]
    obstore.delete(store, CLOCK_KEY)
    times = []
    for _ in range(3):
        tag, holder = _take(store, "waiter", clock)
        assert tag is None and 0 < holder["left_s"] <= holder["lease_s"] + 1
        times.append(clock())
        time.sleep(0.05)
    with pytest.raises(FileNotFoundError):
        obstore.head(store, CLOCK_KEY)  # later polls wrote no probe
    assert probed <= times[0] < times[1] < times[2]  # the store's time, carried on locally


def test_store_options_with_numbers_and_a_missing_scheduler_file_are_one_line(
    s3: S3, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    url = s3.url("numbers.zarr")
    assert main(["run", str(_config(tmp_path, url, store_options={"region": 5}))]) == 0
    assert "Traceback" not in capsys.readouterr().err
    cluster = {"workers": None, "scheduler_file": "~/no/such/scheduler.json"}
    assert main(["run", str(_config(tmp_path, url, "sf", cluster=cluster))]) == 1
    err = capsys.readouterr().err
    assert "no scheduler file at" in err and "~" not in err and len(err.strip().splitlines()) == 1


def test_an_expired_lease_is_taken_over_by_exactly_one(s3: S3) -> None:
    # A driver killed by SIGKILL leaves its lease behind; once expired, one taker wins the CAS.
    store = s3.store("dead.zarr.lock")
    dead = {"owner": "gone", "host": "elsewhere", "pid": 1, "lease_s": 0.0}
    obstore.put(store, LOCK_KEY, json.dumps(dead).encode(), mode="create")
    time.sleep(1.1)  # Last-Modified has whole seconds: a lease is live for one more (lease.py)
    barrier, wins = threading.Barrier(4), []

    def take() -> None:
        barrier.wait()
        wins.append(_take(store, f"driver-{threading.get_ident()}")[0] is not None)

    threads = [threading.Thread(target=take) for _ in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert sorted(wins) == [False] * 3 + [True]


def test_a_driver_killed_mid_run_on_s3_resumes_to_the_same_bytes(
    s3: S3, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # The killed driver's lease, short for a short test. It is renewed every third of its life,
    # so at the kill 4 to 6 s remain for the refused run below to meet it (with 3 s, a run that
    # took 2 s to reach the lease under load found it expired and went on).
    monkeypatch.setenv("DPFRACTAL_LEASE_S", "6")
    grid = {"resolution": [96, 96], "tile": 8}
    local = tmp_path / "local.zarr"
    flip = {"pendulum": "second", "angle": "pi", "t_max": 12.0}
    assert main(["run", str(_config(tmp_path, str(local), "local", grid=grid, flip=flip))]) == 0
    url = s3.url("killed.zarr")
    config = _config(tmp_path, url, grid=grid, flip=flip)
    driver = subprocess.Popen(
        [str(Path(sys.executable).with_name("dpfractal")), "run", str(config)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        wait_for(lambda: any("status/c/" in key for key in s3.objects("killed.zarr")), 60, "a tile")
    finally:
        os.kill(driver.pid, signal.SIGKILL)
        driver.wait()
    # The dead driver's lease holds the store until it expires, and the refusal says when.
    assert main(["run", str(config)]) == 2
    assert "its lease expires at" in capsys.readouterr().err
    wait_for(lambda: not open_store(url).locked(), 20, "the dead driver's lease to expire")
    assert main(["run", str(config)]) == 0
    assert s3.chunk_bytes("killed.zarr") == chunk_bytes(local)


def test_workers_elsewhere_need_only_the_url(
    s3: S3, tmp_path: Path, reference: Path, monkeypatch
) -> None:
    # Scheduler and workers started from another folder with another HOME: nothing of the
    # driver's machine but the store's URL and the service's environment reaches them.
    elsewhere = tmp_path / "elsewhere"
    (elsewhere / "home").mkdir(parents=True)
    monkeypatch.chdir(elsewhere)
    monkeypatch.setenv("HOME", str(elsewhere / "home"))
    cluster = DaskCluster(elsewhere)
    try:
        cluster.add_worker()
        cluster.wait_for_workers(1)
        monkeypatch.chdir(tmp_path)
        url = s3.url("remote.zarr")
        scheduler_file = {"workers": None, "scheduler_file": str(cluster.scheduler_file)}
        config = _config(tmp_path, url, cluster=scheduler_file)
        assert main(["run", str(config)]) == 0
    finally:
        cluster.close()
    assert s3.chunk_bytes("remote.zarr") == chunk_bytes(reference)


@pytest.mark.parametrize(
    ("store", "environment", "message"),
    [
        ("s3://no-such-bucket-here/x.zarr", {}, "NoSuchBucket"),
        ("ftp://host/x.zarr", {}, "unsupported URL scheme 'ftp'"),
    ],
)
def test_bad_object_stores_are_one_line_exit_2(
    s3: S3, tmp_path: Path, store: str, environment: dict, message: str, monkeypatch, capsys
) -> None:
    for name, value in environment.items():
        monkeypatch.setenv(name, value)
    config = _config(tmp_path, store.format(bucket=s3.bucket))
    assert main(["run", str(config)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert S3.SECRET not in err


def test_an_endpoint_that_never_answers_is_one_line_exit_1_once_the_retry_budget_is_spent(
    s3: S3, tmp_path: Path, monkeypatch, capsys
) -> None:
    # Nobody listens there: no different from an outage, so it is retried (exit 1, as for a
    # scheduler that does not answer), within a budget made short here.
    monkeypatch.setenv("AWS_ENDPOINT_URL", "http://127.0.0.1:9")
    url = s3.url("x.zarr")
    config = _config(tmp_path, url, store_options={"retry_timeout": "1s"})
    assert main(["run", str(config)]) == 1
    err = capsys.readouterr().err
    assert "does not answer" in err and "retry budget" in err and url in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_submit_to_s3_survives_a_killed_worker(
    s3: S3, tmp_path: Path, dask_cluster: DaskCluster, capsys: pytest.CaptureFixture[str]
) -> None:
    grid = {"resolution": [64, 64], "tile": 8}
    flip = {"pendulum": "second", "angle": "pi", "t_max": 10.0}
    local = tmp_path / "local.zarr"
    assert main(["run", str(_config(tmp_path, str(local), "local", grid=grid, flip=flip))]) == 0
    url = s3.url("submitted.zarr")
    config = _config(tmp_path, url, grid=grid, flip=flip)
    assert main(["submit", str(config), "--scheduler", dask_cluster.address]) == 0
    assert "submitted 32 tasks" in capsys.readouterr().out
    # Kill one worker once tiles land; dask reschedules its tasks on the other. (The waits look
    # at one listing of the done markers, not at every object's bytes.)
    plan = plan_tiles(load_job(config).grid)
    wait_for(lambda: len(done_tiles(open_store(url), plan)) > 0, 60, "a tile")
    victim = dask_cluster.workers[0]
    os.kill(victim.pid, signal.SIGKILL)
    victim.wait()
    wait_for(lambda: len(done_tiles(open_store(url), plan)) == len(plan), 120, "every tile")
    assert s3.chunk_bytes("submitted.zarr") == chunk_bytes(local)
    assert main(["status", url]) == 0
    assert "state: complete" in capsys.readouterr().out


@pytest.mark.parametrize("done", [1, 3, 6])
def test_an_interrupted_creation_on_s3_is_created_again(
    done: int, s3: S3, tmp_path: Path, reference: Path
) -> None:
    import kernels
    from pipeline.store import creation_steps

    url = s3.url(f"interrupted-{done}.zarr")
    job = load_job(_config(tmp_path, url))
    for step in creation_steps(job, kernels.KERNEL_VERSION)[:done]:
        step()
    assert main(["resume", url]) == 0
    assert s3.chunk_bytes(f"interrupted-{done}.zarr") == chunk_bytes(reference)


@pytest.fixture(scope="module")
def iam_s3(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, object]]:
    """A moto server that checks signatures and IAM policies, in its own process: an admin who
    may do anything, and a reader who may only list and get; a bucket with a finished store.
    """
    import socket

    import boto3

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    # The first six requests (creating the two users, their keys and policies) need no signature.
    environment = dict(os.environ, INITIAL_NO_AUTH_ACTION_COUNT="6")
    server = subprocess.Popen(
        [sys.executable, "-m", "moto.server", "-H", "127.0.0.1", "-p", str(port)],
        env=environment,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    endpoint = f"http://127.0.0.1:{port}"
    try:
        wait_for(lambda: _answers(endpoint), 30, "the moto server")
        unsigned = {"aws_access_key_id": "bootstrap", "aws_secret_access_key": "bootstrap"}
        iam = boto3.client("iam", endpoint_url=endpoint, region_name="us-east-1", **unsigned)
        keys = {}
        for user, actions in (("admin", ["s3:*"]), ("reader", ["s3:GetObject", "s3:ListBucket"])):
            iam.create_user(UserName=user)
            keys[user] = iam.create_access_key(UserName=user)["AccessKey"]
            statement = {"Effect": "Allow", "Action": actions, "Resource": "*"}
            document = json.dumps({"Version": "2012-10-17", "Statement": [statement]})
            iam.put_user_policy(UserName=user, PolicyName=user, PolicyDocument=document)
        yield {"endpoint": endpoint, "keys": keys, "bucket": "guarded"}
    finally:
        server.kill()
        server.wait()


def _answers(endpoint: str) -> bool:
    # A TCP connection only: an HTTP request would use up one of the unsigned requests.
    import socket

    host, port = endpoint.removeprefix("http://").split(":")
    try:
        socket.create_connection((host, int(port)), timeout=1).close()
    except OSError:
        return False
    return True


def _admin_s3(iam_s3) -> object:
    # Explicit keys: boto3's default session caches the first credentials it found.
    import boto3

    key = iam_s3["keys"]["admin"]
    return boto3.client(
        "s3",
        endpoint_url=iam_s3["endpoint"],
        region_name="us-east-1",
        aws_access_key_id=key["AccessKeyId"],
        aws_secret_access_key=key["SecretAccessKey"],
    )


def _as(monkeypatch, iam_s3, user: str, secret: str | None = None) -> None:
    key = iam_s3["keys"][user]
    monkeypatch.setenv("AWS_ENDPOINT_URL", iam_s3["endpoint"])
    monkeypatch.setenv("AWS_ALLOW_HTTP", "true")
    monkeypatch.setenv("AWS_REGION", "us-east-1")
    monkeypatch.setenv("AWS_ACCESS_KEY_ID", key["AccessKeyId"])
    monkeypatch.setenv("AWS_SECRET_ACCESS_KEY", secret or key["SecretAccessKey"])


def test_wrong_credentials_and_a_read_only_bucket_are_one_line_exit_2(
    iam_s3, tmp_path: Path, monkeypatch, capsys: pytest.CaptureFixture[str]
) -> None:

    _as(monkeypatch, iam_s3, "admin")
    _admin_s3(iam_s3).create_bucket(Bucket="guarded")
    url = "s3://guarded/map.zarr"
    assert main(["run", str(_config(tmp_path, url))]) == 0
    # Wrong credentials: refused in one line, naming the store and the cause.
    _as(monkeypatch, iam_s3, "admin", secret="not-the-secret")
    capsys.readouterr()
    for argv in (["status", url], ["run", str(_config(tmp_path, url))], ["render", url]):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith(f"error: {url}") and "SignatureDoesNotMatch" in err, err
        assert len(err.strip().splitlines()) == 1 and "not-the-secret" not in err
    # A read-only bucket: the store is read, and a new one is refused before anything is written.
    _as(monkeypatch, iam_s3, "reader")
    assert main(["status", url]) == 0
    capsys.readouterr()
    new = "s3://guarded/new.zarr"
    assert main(["run", str(_config(tmp_path, new, "new"))]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {new}: cannot take the store's lock (AccessDenied")
    assert len(err.strip().splitlines()) == 1
    _as(monkeypatch, iam_s3, "admin")
    written = obstore.list(obstore.store.from_url("s3://guarded"), prefix="new.zarr").collect()
    assert not written and open_store(url).exists()
