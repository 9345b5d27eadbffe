"""`dpfractal zoom` on the job's scheduler: a real `dask scheduler` and two `dask worker`s."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import DaskCluster, chunk_bytes, tiny_config

from pipeline.cli import main
from pipeline.compute import cluster, run_job
from pipeline.config import load_job

ZOOMS = {"bud": {"theta1": [1.1, 2.2], "theta2": [0.8, 1.7]}}


def _map(folder: Path, cluster: dict) -> Path:
    """A small computed map whose saved job names `cluster` (computed here, in-process)."""
    config = tiny_config(folder / "map.zarr", zooms=ZOOMS) | {"cluster": cluster}
    job = load_job(config)
    run_job(job)
    return job.store


def _executed(address: str) -> int:
    from distributed import Client

    with Client(address, timeout=30) as client:
        counts = client.run(lambda dask_worker: dask_worker.state.executed_count)
    return sum(counts.values())


def test_zoom_runs_on_the_jobs_scheduler(
    tmp_path: Path, dask_cluster: DaskCluster, capsys: pytest.CaptureFixture[str]
) -> None:
    store = _map(tmp_path / "on-cluster", {"scheduler": dask_cluster.address})
    before = _executed(dask_cluster.address)
    assert main(["zoom", str(store), "bud", "--resolution", "22", "--out", str(tmp_path)]) == 0
    assert "Traceback" not in capsys.readouterr().err
    assert _executed(dask_cluster.address) > before, "the zoom's tile ran on the cluster"
    # The same zoom computed in this process gives the same bytes.
    local = _map(tmp_path / "here", {"workers": 0})
    assert main(["zoom", str(local), "bud", "--resolution", "22", "--out", str(tmp_path)]) == 0
    assert chunk_bytes(store.parent / "map-bud-22.zarr") == chunk_bytes(
        local.parent / "map-bud-22.zarr"
    )


def test_zoom_workers_option_overrides_the_scheduler(
    tmp_path: Path, dask_cluster: DaskCluster
) -> None:
    store = _map(tmp_path, {"scheduler": dask_cluster.address})
    before = _executed(dask_cluster.address)
    argv = [
        "zoom",
        str(store),
        "bud",
        "--resolution",
        "22",
        "--workers",
        "0",
        "--out",
        str(tmp_path / "renders"),
    ]
    assert main(argv) == 0
    assert _executed(dask_cluster.address) == before


def test_zoom_with_an_unreachable_scheduler_is_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT_S", 1)
    store = _map(tmp_path, {"scheduler": "tcp://127.0.0.1:9"})
    capsys.readouterr()
    assert main(["zoom", str(store), "bud", "--resolution", "22"]) == 1
    err = capsys.readouterr().err
    assert "cannot reach the scheduler at tcp://127.0.0.1:9" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
