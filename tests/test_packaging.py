"""A wheel built from the repository holds every package and sub-package, and nothing else;
the dependency bounds that keep pip from backtracking say what they must.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tomllib
import zipfile
from importlib import metadata
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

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
    assert "dpfractal = pipeline.cli:entry" in zipfile.ZipFile(wheel).read(entry_points).decode()


def _listed(extra: str | None = None) -> list[Requirement]:
    """pyproject.toml's requirements: of one extra, or all of them."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    extras = project["optional-dependencies"]
    listed = extras[extra] if extra else [*project["dependencies"], *sum(extras.values(), [])]
    return [Requirement(line) for line in listed]


def _requirements(extra: str | None = None) -> dict[str, Requirement]:
    return {canonicalize_name(req.name): req for req in _listed(extra)}


def test_the_aws_bounds_match_the_botocore_window_of_aiobotocore() -> None:
    # pip backtracked through dozens of boto3 releases when the newest boto3's botocore was
    # one aiobotocore refuses (pyproject.toml, the `s3` extra). The bounds hold only while
    # they say what the installed aiobotocore says: checked offline, from its metadata.
    ours = _requirements()
    aiobotocore = metadata.version("aiobotocore")
    assert ours["aiobotocore"].specifier.contains(aiobotocore)
    (theirs,) = [
        Requirement(line)
        for line in metadata.requires("aiobotocore") or []
        if canonicalize_name(Requirement(line).name) == "botocore" and "extra" not in line
    ]
    # Every mention of botocore (the `s3` and `test` extras) says the same.
    for req in _listed():
        if canonicalize_name(req.name) == "botocore":
            assert req.specifier == theirs.specifier
    # boto3 X.Y.Z needs botocore >= X.Y.Z of the same minor release: the same window.
    assert ours["boto3"].specifier == theirs.specifier
    for name in ("boto3", "botocore"):
        assert ours[name].specifier.contains(metadata.version(name))


def test_the_test_extra_pulls_in_every_test_only_part() -> None:
    # `pip install -e '.[test]'` then `python -m pytest` must run the whole default suite.
    test = _requirements("test")
    for needed in ("pytest", "hypothesis", "moto", "boto3", "playwright", "nbclient", "ipykernel"):
        assert needed in test
    assert "dpfractal" in test and "s3" in test["dpfractal"].extras
    assert "s3fs" in _requirements("s3")
