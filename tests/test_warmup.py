"""pipeline/compute/warmup.py: kernels compile once per machine, announced in one line."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from conftest import tiny_config

from pipeline.compute.warmup import announcement, job_kernels, warm_up
from pipeline.config import load_job

ROOT = Path(__file__).resolve().parents[1]


def test_a_job_needs_the_kernels_of_its_metrics_each_once(tmp_path: Path) -> None:
    path = tmp_path / "job.yaml"
    config = tiny_config(tmp_path / "job.zarr", metrics=["flip_time", "certainty", "megno"])
    path.write_text(yaml.safe_dump(config))
    needed = job_kernels(load_job(path))
    assert sorted(needed) == ["chaos_indicators", "flip_times"]  # certainty: flip_times again
    path.write_text(yaml.safe_dump(tiny_config(tmp_path / "job.zarr")))
    assert job_kernels(load_job(path)) == ("flip_times",)


def test_the_announcement_says_what_once_per_machine_and_cpu_and_how_long() -> None:
    line = announcement(["flip_times", "chaos_indicators"])
    assert line.startswith("compiling the flip-time and chaos-indicator kernels for this CPU (")
    assert "once per machine and CPU" in line and re.search(r"about \d+ (s|min)$", line)
    assert "\n" not in line


def test_a_warm_kernel_is_neither_compiled_again_nor_announced() -> None:
    warm_up(["simulate"])  # this process: compiled or loaded now at the latest
    said: list[str] = []
    assert warm_up(["simulate"], said.append) == [] and said == []


def test_worker_processes_on_one_machine_compile_a_cold_kernel_once(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Real LocalCluster worker processes with an empty cache, all warming up at once: one
    # compiles (and says so), the others wait on the machine's lock and find it cached.
    from distributed import Client, LocalCluster

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cache"))

    def warm() -> tuple[list[str], list[str]]:
        from pipeline.compute.warmup import warm_up

        said: list[str] = []
        return warm_up(["simulate"], said.append), said

    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address="127.0.0.1:0"
        ) as cluster,
        Client(cluster) as client,
    ):
        answers = list(client.run(warm).values())
    assert sorted(compiled for compiled, _ in answers) == [[], ["simulate"]]
    assert sorted(len(said) for _, said in answers) == [0, 1]


def test_a_cold_first_run_with_two_workers_compiles_once_and_says_so_once(
    tmp_path: Path,
) -> None:
    # The whole command, cold: numba's cache log (NUMBA_DEBUG_CACHE) counts every compiled
    # kernel saved, in the driver and in both worker processes (their output is the driver's).
    path = tmp_path / "job.yaml"
    config = tiny_config(tmp_path / "job.zarr", cluster={"workers": 2})
    path.write_text(yaml.safe_dump(config))
    env = {
        **os.environ,
        "NUMBA_CACHE_DIR": str(tmp_path / "cache"),
        "NUMBA_DEBUG_CACHE": "1",
        "PYTHONPATH": str(ROOT),
        # numba's cache lines come from the command and from its worker, each block-buffered
        # into the pipe otherwise: a worker's line could wait in its buffer until it exits.
        "PYTHONUNBUFFERED": "1",
    }
    command = [str(Path(sys.executable).with_name("dpfractal")), "run", str(path)]

    def run() -> str:
        done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=900)
        assert done.returncode == 0, done.stderr
        return done.stdout

    cold = run()
    assert len(re.findall(r"compiling the flip-time kernel", cold)) == 1, cold
    assert len(re.findall(r"data saved to .*flip_core\.flip_times_core", cold)) == 1, cold
    (tmp_path / "job.zarr").rename(tmp_path / "first.zarr")
    warm = run()
    assert "compiling" not in warm and "data saved to" not in warm, warm


_REGISTER = """
import importlib, json, sys
from pipeline.compute.warmup import WITHOUT, register_numba
before = [importlib.import_module(name) for name in sys.argv[1:]]
register_numba()
unloaded = [name for name in WITHOUT if name not in sys.modules]
kept = all(sys.modules[module.__name__] is module for module in before)
for name in WITHOUT:
    importlib.import_module(name)  # importable again afterwards
from numba.core.registry import cpu_target
print(json.dumps({"registered": "numba.np.arraymath" in sys.modules, "unloaded": unloaded,
                  "kept": kept, "target": cpu_target.target_context.codegen().magic_tuple()}))
"""
_TARGET = """
import json
import kernels.flips
from numba.core.registry import cpu_target
print(json.dumps(cpu_target.target_context.codegen().magic_tuple()))
"""


@pytest.mark.parametrize("imported_before", [[], ["scipy.linalg"]])
def test_numba_registers_its_library_without_the_optional_libraries_the_kernels_never_use(
    imported_before: list[str],
) -> None:
    # Two thirds of numba's registration time is scipy's linear algebra and cffi; they stay
    # importable afterwards, and one imported before is left as it was. numba's target is the
    # kernels' (kernels/jit.py's CPU features), or the cache would not be the workers'.
    done = subprocess.run(
        [sys.executable, "-c", _REGISTER, *imported_before],
        cwd=ROOT, capture_output=True, text=True, timeout=300, check=True,
    )  # fmt: skip
    probe = yaml.safe_load(done.stdout)
    target = subprocess.run(
        [sys.executable, "-c", _TARGET],
        cwd=ROOT, capture_output=True, text=True, timeout=300, check=True,
    )  # fmt: skip
    assert probe["target"] == yaml.safe_load(target.stdout)
    assert probe["registered"] and probe["kept"], probe
    assert probe["unloaded"] == [
        name for name in ("scipy.linalg", "cffi") if name not in imported_before
    ]


_HOLD = """
import fcntl, os, time
from kernels import entry_points
from pipeline.compute.warmup import LOCK_NAME
path = os.path.join(entry_points.cache_path("simulate"), LOCK_NAME)
os.makedirs(os.path.dirname(path), exist_ok=True)
handle = open(path, "a")
fcntl.flock(handle, fcntl.LOCK_EX)
print("held", flush=True)
time.sleep(600)
"""
_WARM = """
import json, logging
logging.basicConfig(level=logging.WARNING, format="%(message)s")
from pipeline.compute.warmup import warm_up
print(json.dumps(warm_up(["simulate"], lambda line: None, lock_wait_s=1.0)))
"""


def test_a_compile_lock_held_past_its_wait_is_given_up_and_the_kernel_compiled_here(
    tmp_path: Path,
) -> None:
    # A process that took the machine's compile lock and hangs (here: sleeps holding it) must
    # not stop the others: past the wait they warn once and compile on their own.
    import json

    env = os.environ | {"NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    with subprocess.Popen(
        [sys.executable, "-c", _HOLD], env=env, cwd=ROOT, stdout=subprocess.PIPE, text=True
    ) as holder:
        try:
            assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
            warmed = subprocess.run(
                [sys.executable, "-c", _WARM],
                env=env,
                cwd=ROOT,
                capture_output=True,
                text=True,
                timeout=300,
            )
        finally:
            holder.kill()
    assert warmed.returncode == 0, warmed.stderr
    assert json.loads(warmed.stdout) == ["simulate"]
    assert "has held" in warmed.stderr and "compiling here without it" in warmed.stderr


def test_explore_compiles_a_cold_kernel_once_before_its_workers_load_it(tmp_path: Path) -> None:
    # `explore` with live detail on this machine: the command compiles the flip kernel (one
    # line, before the page is served) and its LocalCluster worker loads it from the cache
    # when it warms up, instead of compiling it again inside the first zoom.
    import select
    import signal
    import time

    from pipeline.compute import run_job

    run_job(load_job(tiny_config(tmp_path / "map.zarr")))
    env = {
        **os.environ,
        "NUMBA_CACHE_DIR": str(tmp_path / "cache"),
        "NUMBA_DEBUG_CACHE": "1",
        "PYTHONPATH": str(ROOT),
        # numba's cache lines come from the command and from its worker, each block-buffered
        # into the pipe otherwise: a worker's line could wait in its buffer until it exits.
        "PYTHONUNBUFFERED": "1",
    }
    command = [
        str(Path(sys.executable).with_name("dpfractal")),
        "explore",
        str(tmp_path / "map.zarr"),
    ]
    server = subprocess.Popen(
        [*command, "--port", "0", "--no-browser", "--workers", "1"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    said, raw = "", b""
    loaded = re.compile(r"data loaded from .*flip_core\.flip_times_core")
    try:
        deadline = time.monotonic() + 300
        # Raw reads, never a readline: two processes share the pipe, and a line one of them
        # has half written must not block the wait.
        while not (loaded.search(said) and "explorer at " in said):
            assert time.monotonic() < deadline and server.poll() is None, said
            if select.select([server.stdout], [], [], 1.0)[0]:
                raw += os.read(server.stdout.fileno(), 65536)
                said = raw.decode(errors="replace")
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(timeout=60)
        server.stdout.close()
    served = said.index("explorer at ")
    assert len(re.findall(r"compiling the flip-time kernel", said[:served])) == 1, said
    assert len(re.findall(r"data saved to .*flip_core\.flip_times_core", said)) == 1, said


def test_the_picture_code_leaves_numbas_target_the_kernels_cpu_features() -> None:
    # datashader's import makes numba's CPU target; the picture code imports kernels/jit.py
    # first, so that a process that draws and then computes (explore, zoom) compiles and loads
    # the kernels its workers cache. (On a CPU without AVX-512 the features are numba's own.)
    code = (
        "import {}; from numba.core.registry import cpu_target; "
        "print(cpu_target.target_context.codegen().magic_tuple())"
    )
    targets = {
        module: subprocess.run(
            [sys.executable, "-c", code.format(module)], capture_output=True, text=True, check=True
        ).stdout
        for module in ("pipeline.pictures.raster", "kernels.jit")
    }
    assert targets["pipeline.pictures.raster"] == targets["kernels.jit"], targets


def test_a_worker_that_preloads_the_task_module_is_ready_before_its_first_task() -> None:
    # `run`'s own LocalCluster, real worker processes: each registered numba's library and
    # loaded zarr's codecs while it started (pipeline.compute.tasks.dask_setup), and froze
    # what it held then.
    from distributed import Client

    from pipeline.compute.cluster import local_cluster

    cluster = local_cluster(1)
    try:
        with Client(cluster) as client:
            states = client.run(
                lambda: (
                    "numba.np.arraymath" in sys.modules,
                    "zarr.codecs.zstd" in sys.modules,
                    __import__("gc").get_freeze_count(),
                )
            )
    finally:
        cluster.close()
    ((registered, codecs, frozen),) = states.values()
    assert registered
    assert codecs
    assert frozen > 0
