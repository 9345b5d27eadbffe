"""Start-up is part of the interface: help, a config error and a missing store answer without
loading the heavy libraries (dask, distributed, zarr, numba, the drawing stack), and a small job
with the default cluster settings runs in the driver's process, without dask.

Each check runs in a fresh interpreter (an import made by another test would hide one), calls
`main([...])` in it and reports what `sys.modules` then holds. No timings are asserted: how
fast this is is measured by scripts/bench_startup.py.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from conftest import tiny_config

ROOT = Path(__file__).resolve().parents[1]
# What a command that only answers must not load (STYLE.md, "Start-up is part of the
# interface"), and rich: typer writes help and the error line writes itself without it.
# numpy and pydantic are light enough to read a config with.
HEAVY = (
    "dask",
    "distributed",
    "zarr",
    "numba",
    "datashader",
    "bokeh",
    "xarray",
    "matplotlib",
    "rich",
)

_PROBE = """
import contextlib, io, json, sys
import pipeline.cli
out, err = io.StringIO(), io.StringIO()
with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
    statuses = [pipeline.cli.main(argv) for argv in json.loads(sys.argv[1])]
loaded = sorted(name for name in json.loads(sys.argv[2]) if name in sys.modules)
homes = sorted({name for name in sys.modules if name.removeprefix("pipeline.cli.") in
                sys.modules["pipeline.cli.app"].HOMES.values()})
print(json.dumps({"status": statuses[-1], "statuses": statuses, "loaded": loaded,
                  "homes": homes, "out": out.getvalue(), "err": err.getvalue()}))
"""


def _probe(*argvs: list[str], cwd: Path = ROOT) -> dict[str, object]:
    """main(argv) for each argv in turn in one fresh interpreter: the statuses (the last's as
    `status`), the output, the HEAVY modules loaded by then, and the command modules (`homes`).
    """
    done = subprocess.run(
        [sys.executable, "-c", _PROBE, json.dumps(argvs), json.dumps(HEAVY)],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=300,
        check=True,
    )
    return json.loads(done.stdout)


def _commands() -> list[str]:
    import typer

    from pipeline.cli import app

    return sorted(typer.main.get_command(app).commands)  # type: ignore[attr-defined]


def test_every_command_lives_where_the_table_of_homes_says_in_the_order_of_the_help() -> None:
    import typer

    from pipeline.cli import app
    from pipeline.cli.app import HOMES

    commands = typer.main.get_command(app).commands  # type: ignore[attr-defined]
    assert list(commands) == list(HOMES)
    homes = {name: command.callback.__module__ for name, command in commands.items()}
    assert homes == {name: f"pipeline.cli.{module}" for name, module in HOMES.items()}


def test_a_command_imports_its_own_module_alone_and_the_help_all_of_them() -> None:
    from pipeline.cli.app import HOMES

    assert _probe(["status", "--help"])["homes"] == ["pipeline.cli.jobs"]
    assert _probe(["--help"])["homes"] == sorted(f"pipeline.cli.{m}" for m in set(HOMES.values()))
    typo = _probe(["rnu", "job.yaml"])  # all of them, to say which name was meant
    assert typo["status"] == 2 and "Did you mean 'run'?" in str(typo["err"])


def test_the_help_of_every_command_loads_no_heavy_library() -> None:
    commands = _commands()
    assert len(commands) >= 16
    probe = _probe(["--help"], *([command, "--help"] for command in commands))
    assert probe["statuses"] == [0] * (1 + len(commands)), probe["err"]
    assert probe["loaded"] == []


def test_a_misspelt_key_is_one_line_with_exit_2_and_loads_no_heavy_library(
    tmp_path: Path,
) -> None:
    config = tiny_config("job.zarr")
    config["grid"]["resolutoin"] = config["grid"].pop("resolution")
    path = tmp_path / "job.yaml"
    path.write_text(yaml.safe_dump(config))
    probe = _probe(["run", str(path)])
    assert probe["status"] == 2
    assert probe["err"] == "error: grid.resolutoin: unknown key; did you mean resolution?\n"
    assert probe["loaded"] == []
    assert probe["homes"] == ["pipeline.cli.jobs"]
    assert not (tmp_path / "job.zarr").exists()


def test_yaml_that_does_not_parse_loads_no_heavy_library(tmp_path: Path) -> None:
    path = tmp_path / "job.yaml"
    path.write_text("grid: [\n")
    probe = _probe(["run", str(path)])
    assert probe["status"] == 2
    assert str(probe["err"]).startswith(f"error: {path}: not valid YAML")
    assert probe["loaded"] == []


@pytest.mark.parametrize("command", ["status", "resume", "verify", "extend", "render", "explore"])
def test_a_missing_store_is_refused_before_zarr_loads(tmp_path: Path, command: str) -> None:
    missing = tmp_path / "nothing.zarr"
    probe = _probe([command, str(missing), *(["--t-max", "9"] if command == "extend" else [])])
    assert probe["status"] == 2
    assert probe["err"] == f"error: {missing}: no such store\n"
    assert probe["loaded"] == []


def test_a_small_job_with_default_settings_runs_here_without_dask(tmp_path: Path) -> None:
    # The 32 x 32 map at t_max 0.5 s: `workers: auto` (the default) computes it in
    # the driver's process; a LocalCluster would cost more than the whole job.
    config = tiny_config("small.zarr", flip={"t_max": 0.5}, grid={"tile": 256})
    del config["cluster"]
    (tmp_path / "small.yaml").write_text(yaml.safe_dump(config))
    probe = _probe(["run", "small.yaml"], cwd=tmp_path)
    assert probe["status"] == 0, probe["err"]
    assert "local cluster" not in str(probe["out"])
    assert "1,024 points" in str(probe["out"])
    assert "dask" not in probe["loaded"] and "distributed" not in probe["loaded"]
    status = _probe(["status", "small.zarr"], cwd=tmp_path)
    assert status["status"] == 0
    assert "tiles: 1 / 1 done" in str(status["out"])
    # status reads the store's metadata as JSON and lists its done markers (no zarr), names the
    # job's tolerances without the compiler (kernels/rules.py), and prints through rich.
    assert status["loaded"] == ["rich"], status["loaded"]
