"""`workers: auto`: a job small enough for one process is computed in the driver's process, a
larger one on a LocalCluster of one worker per CPU (compute/cluster.py, choose_cluster)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml
from conftest import tiny_config

from pipeline.cli import main
from pipeline.compute import cluster
from pipeline.compute.cluster import IN_PROCESS_WORK, choose_cluster, local_cpus
from pipeline.compute.scheduler import estimate_work
from pipeline.config import Cluster, load_job

AUTO = Cluster(workers="auto")


def _job(tmp_path: Path, **sections: object):
    return load_job(tiny_config(tmp_path / "job.zarr", **sections))


def test_the_issues_small_job_is_computed_here(tmp_path: Path) -> None:
    # 32 x 32 cells at t_max 0.5 s: a few hundred cell-seconds, milliseconds of kernel time.
    job = _job(tmp_path, flip={"t_max": 0.5})
    assert 0 < estimate_work(job) < 1024 * 0.5
    assert choose_cluster(AUTO, [job]) == Cluster(workers=0)


def test_a_large_job_gets_a_local_cluster_of_one_worker_per_cpu(tmp_path: Path) -> None:
    # The quickstart's 512 x 512 map at t_max 25 s: millions of cell-seconds.
    job = _job(tmp_path, flip={"t_max": 25.0}, grid={"resolution": [512, 512], "tile": 128})
    assert estimate_work(job) > 4 * IN_PROCESS_WORK  # half of it: the mirror tiles are free
    assert choose_cluster(AUTO, [job]) == Cluster(workers=local_cpus())


def test_the_work_counts_only_cells_outside_the_island_and_grows_with_t_max(
    tmp_path: Path,
) -> None:
    inside = _job(tmp_path, grid={"theta1": [-0.3, 0.3], "theta2": [-0.3, 0.3]})
    assert estimate_work(inside) == 0.0  # the seed's island: nothing to integrate
    short, long = (_job(tmp_path, flip={"t_max": t}) for t in (2.0, 20.0))
    assert math.isclose(estimate_work(long), 10 * estimate_work(short))
    assert estimate_work(short) < 32 * 32 * 2.0  # the island of the whole map is left out


def test_jobs_run_together_are_sized_together(tmp_path: Path) -> None:
    job = _job(tmp_path, flip={"t_max": 10.0}, grid={"resolution": [128, 128], "tile": 64})
    copies = math.ceil(IN_PROCESS_WORK / estimate_work(job)) + 1
    assert choose_cluster(AUTO, [job]) == Cluster(workers=0)
    assert choose_cluster(AUTO, [job] * copies) == Cluster(workers=local_cpus())


@pytest.mark.parametrize(
    "settings",
    [Cluster(workers=0), Cluster(workers=3), Cluster(scheduler="tcp://127.0.0.1:8786")],
)
def test_any_other_setting_is_kept(tmp_path: Path, settings: Cluster) -> None:
    assert choose_cluster(settings, [_job(tmp_path)]) == settings


def test_auto_over_the_threshold_runs_on_a_real_local_cluster(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # Any job is "large" with the threshold at zero: the default settings start a LocalCluster.
    monkeypatch.setattr(cluster, "IN_PROCESS_WORK", 0.0)
    config = tiny_config(tmp_path / "job.zarr", flip={"t_max": 0.5})
    del config["cluster"]
    (tmp_path / "job.yaml").write_text(yaml.safe_dump(config))
    assert main(["run", str(tmp_path / "job.yaml")]) == 0
    out = capsys.readouterr().out
    assert f"local cluster: {local_cpus()} worker processes up" in out
    assert "1,024 points" in out


def test_errors_in_callbacks_on_the_clients_event_loop_stay_off_the_terminal() -> None:
    # A Ctrl-C that lands before distributed's `sync` has made its future makes its cancel
    # callback raise NameError, which tornado logs with a traceback; the driver says one line.
    import logging

    callbacks = logging.getLogger("tornado.application")
    assert callbacks.isEnabledFor(logging.ERROR)
    with cluster.quiet_dask():
        assert not callbacks.isEnabledFor(logging.ERROR)
        assert not logging.getLogger("distributed.client").isEnabledFor(logging.ERROR)
    assert callbacks.isEnabledFor(logging.ERROR)
