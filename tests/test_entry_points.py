"""kernels/entry_points.py: one compiled specialisation per kernel, and the cheap cache look."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

import kernels
from kernels import entry_points

ROOT = Path(__file__).resolve().parents[1]


def test_each_public_kernel_compiles_only_the_signature_its_entry_point_names() -> None:
    # One specialisation per core: the warm-up compiles exactly what the kernels then run.
    a, b = np.array([2.0, -1.0, 0.5]), np.array([2.5, 1.0, 0.1])
    _, states = kernels.flip_times(a, b, t_max=1.0, with_states=True)
    kernels.continue_flips(a[:1], b[:1], states[:1], t_max=1.5)
    kernels.flip_times(a, b, kernels.Pendulum(model="rod", g=1), t_max=1.0, pendulum="either")
    kernels.chaos_indicators(a, b, t_max=0.5)
    kernels.simulate(a, b, [0.0, 0.5])
    for name, core in entry_points.CORES.items():
        assert set(core.overloads) == {entry_points.signature(name)}, name
        assert entry_points.is_compiled(name)


def _run(code: str, env: dict[str, str], pythonpath: Path = ROOT) -> dict:
    env = {**os.environ, **env, "PYTHONPATH": str(pythonpath)}
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600,
        cwd=pythonpath,  # not the worktree: `python -c` puts the folder it runs in first
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.splitlines()[-1])


_LOOK = """
import json
from kernels import entry_points as e
before = e.is_cached("simulate")
path = e.cache_path("simulate")
if not before:
    e.compile_kernel("simulate")
print(json.dumps({"before": before, "after": e.is_cached("simulate"), "path": path,
                  "compiled": e.is_compiled("simulate")}))
"""


def test_a_kernel_is_cold_in_an_empty_cache_and_cached_for_the_next_process(
    tmp_path: Path,
) -> None:
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    first = _run(_LOOK, env)
    assert not first["before"] and first["after"] and first["compiled"]
    assert first["path"].startswith(str(tmp_path / "cache"))  # NUMBA_CACHE_DIR is respected
    second = _run(_LOOK, env)
    assert second["before"]


def test_a_read_only_install_caches_in_the_users_cache_folder(tmp_path: Path) -> None:
    # numba's own rule: no writable __pycache__ beside the sources -> the user-wide cache. A
    # file where the folder would be makes it unwritable even for root.
    install = tmp_path / "install"
    shutil.copytree(ROOT / "kernels", install / "kernels", ignore=shutil.ignore_patterns("__*"))
    (install / "kernels" / "__pycache__").write_text("not a folder")
    env = {"XDG_CACHE_HOME": str(tmp_path / "user-cache"), "NUMBA_CACHE_DIR": ""}
    first = _run(_LOOK, env, pythonpath=install)
    assert first["path"].startswith(str(tmp_path / "user-cache" / "numba"))
    assert not first["before"] and first["after"]
