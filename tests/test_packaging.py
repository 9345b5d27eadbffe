"""A wheel built from the repository holds every package and sub-package, and nothing else."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_wheel_holds_every_sub_package(tmp_path: Path) -> None:
    # Build from a copy: setuptools writes build/ and *.egg-info beside the sources.
    source = tmp_path / "source"
    source.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, source / name)
    for package in ("kernels", "pipeline"):
        shutil.copytree(
            ROOT / package, source / package, ignore=shutil.ignore_patterns("__pycache__")
        )
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--no-index",
         "--quiet", "-w", str(tmp_path / "dist"), str(source)],
        check=True,
    )  # fmt: skip
    (wheel,) = (tmp_path / "dist").glob("dpfractal-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    packages = {
        str(init.relative_to(ROOT))
        for root in ("kernels", "pipeline")
        for init in (ROOT / root).rglob("__init__.py")
    }
    wings = ("cli", "compute", "experiments", "metrics", "pictures", "store")
    assert {f"pipeline/{wing}/__init__.py" for wing in wings} <= packages
    assert packages <= names, sorted(packages - names)
    modules = {
        str(p.relative_to(ROOT)) for r in ("kernels", "pipeline") for p in (ROOT / r).rglob("*.py")
    }
    assert {name for name in names if name.endswith(".py")} == modules
    entry_points = next(name for name in names if name.endswith("entry_points.txt"))
    assert "dpfractal = pipeline.cli:main" in zipfile.ZipFile(wheel).read(entry_points).decode()
