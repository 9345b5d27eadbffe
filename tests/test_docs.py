"""The docs cannot rot: the site builds strictly, the tutorial's commands run and do what the
pages say, the README stays short and its test command is the one CI runs.

The tutorial runs in a scratch copy of the repository root (tmp_path): `.venv` links to this
interpreter's environment, `configs/` holds the repository's configs shrunk to tiny jobs, every
`--resolution N` becomes `--resolution 32`, and `dpfractal explore` runs with `--no-browser
--port 0` until its page has been fetched. docs/tutorial/index.md describes this to readers.
"""

from __future__ import annotations

import io
import os
import re
import subprocess
import sys
import urllib.request
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

ROOT = Path(__file__).parents[1]
DOCS = ROOT / "docs"
TUTORIAL = DOCS / "tutorial"
# The lessons in the order the site lists them; each may use what the ones before it wrote.
LESSONS = ("first-map.md", "bud-zoom.md", "explorer.md", "notebook.md")
TINY = {"resolution": [32, 32], "tile": 16, "t_max": 2.0}
FENCE = re.compile(r"^```(\w+)([^\n]*)\n(.*?)^```[ \t]*$", re.MULTILINE | re.DOTALL)
EXPLORE = re.compile(r"^\.venv/bin/dpfractal explore\b")


def fenced_blocks(page: Path) -> list[tuple[str, str, str]]:
    """(language, the rest of the fence line, body) of every fenced block of a page, in order."""
    return [(m.group(1), m.group(2).strip(), m.group(3)) for m in FENCE.finditer(page.read_text())]


def shrink(config: dict) -> dict:
    """A config's tiny twin: 32 x 32 cells in tiles of 16, t_max 2 s, computed in-process."""
    config = dict(config)
    config["grid"] = config["grid"] | {"resolution": TINY["resolution"], "tile": TINY["tile"]}
    config["flip"] = config["flip"] | {"t_max": TINY["t_max"]}
    config["cluster"] = {"workers": 0}
    return config


def _scratch_root(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / ".venv").symlink_to(Path(sys.prefix), target_is_directory=True)
    (folder / "configs").mkdir()
    for path in sorted((ROOT / "configs").glob("*.yaml")):
        config = shrink(yaml.safe_load(path.read_text()))
        (folder / "configs" / path.name).write_text(yaml.safe_dump(config, sort_keys=False))
    return folder


def _environment() -> dict[str, str]:
    env = dict(os.environ)
    env.pop("DPFRACTAL_STORE", None)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    env.setdefault("MPLBACKEND", "Agg")
    return env


def _fetch_explorer(command: str, root: Path) -> dict[str, str]:
    """Start `explore` as the page says, on any free port and without a browser: its page, and
    the text of its widgets as a Bokeh client (a real session over the websocket) receives it."""
    from bokeh.client import pull_session
    from bokeh.models import Div
    from browser import serving

    argv = ["bash", "-c", f"exec {command} --no-browser --port 0"]
    with serving(argv, cwd=root, env=_environment()) as url:
        assert url.startswith("http://127.0.0.1:")
        with urllib.request.urlopen(url, timeout=60) as response:
            assert response.status == 200
            page = response.read().decode()
        with pull_session(url=url) as session:
            texts = [div.text for div in session.document.select({"type": Div})]
    return {"page": page, "texts": "\n".join(texts)}


def _run(argv: list[str], root: Path, what: str) -> None:
    result = subprocess.run(
        argv, cwd=root, env=_environment(), capture_output=True, text=True, timeout=600
    )
    assert result.returncode == 0, f"{what}\n{result.stderr}"


def run_lesson(page: Path, root: Path) -> dict[str, dict[str, str]]:
    """Run every bash and python block of a page in order, in root; the explorer pages fetched.

    Each bash line is a command of its own; the python blocks of a page share one interpreter,
    as the cells of a notebook do (each block runs after the ones before it, up to the next
    bash block)."""
    fetched: dict[str, dict[str, str]] = {}
    session: list[str] = []
    for language, _, body in [*fenced_blocks(page), ("end", "", "")]:
        if language == "python":
            session.append(body)
            continue
        if session and language in ("bash", "end"):
            _run([sys.executable, "-c", "\n".join(session)], root, f"{page.name}:\n{session}")
            session = []
        if language != "bash":
            continue
        for command in body.strip().splitlines():
            command = command.split("  #")[0].strip()
            if EXPLORE.match(command):
                fetched[command] = _fetch_explorer(command, root)
                continue
            command = re.sub(r"--resolution \d+", f"--resolution {TINY['resolution'][0]}", command)
            _run(["bash", "-euo", "pipefail", "-c", command], root, f"{page.name}: {command}")
    return fetched


@pytest.fixture(scope="module")
def tutorial(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str], tuple[Path, dict]]:
    """tutorial(lesson) -> (the scratch root, explorer pages fetched): that lesson run, after
    every lesson before it (each runs once per test session)."""
    root = _scratch_root(tmp_path_factory.mktemp("tutorial") / "repo")
    done: dict[str, dict[str, dict[str, str]]] = {}

    def through(lesson: str) -> tuple[Path, dict[str, dict[str, str]]]:
        for name in LESSONS[: LESSONS.index(lesson) + 1]:
            if name not in done:
                done[name] = run_lesson(TUTORIAL / name, root)
        return root, done[lesson]

    return through


def _decodes(path: Path) -> np.ndarray:
    with Image.open(io.BytesIO(path.read_bytes())) as image:
        pixels = np.asarray(image.convert("RGB"))
    assert pixels.size > 0
    return pixels


def test_the_tutorial_lessons_are_the_pages_of_the_tutorial_folder() -> None:
    pages = {path.name for path in TUTORIAL.glob("*.md")} - {"index.md"}
    assert pages == set(LESSONS)
    nav = (ROOT / "mkdocs.yml").read_text()
    assert [nav.index(f"tutorial/{name}") for name in LESSONS] == sorted(
        nav.index(f"tutorial/{name}") for name in LESSONS
    )


def test_every_config_the_tutorial_shows_is_the_file_it_names() -> None:
    shown = 0
    for name in LESSONS:
        for language, rest, body in fenced_blocks(TUTORIAL / name):
            match = re.search(r'title="([^"]+)"', rest)
            if language == "yaml" and match:
                file = ROOT / match.group(1)
                assert yaml.safe_load(body) == yaml.safe_load(file.read_text()), file.name
                shown += 1
    assert shown >= 2


def test_the_first_map_lesson_computes_and_renders_the_quickstart_map(tutorial) -> None:
    root, _ = tutorial("first-map.md")
    import xarray as xr

    store = xr.open_zarr(root / "out" / "quickstart.zarr")
    assert store.flip_time.shape == (32, 32)
    assert (store.status.values != 0).all()  # every cell computed
    renders = root / "out" / "renders"
    maps = sorted(renders.glob("quickstart-log-*.png"))
    assert maps, sorted(renders.iterdir())
    assert _decodes(maps[0]).shape[:2] == (32, 32)
    _decodes(renders / "quickstart-legend-log.png")
    assert sorted(renders.glob("quickstart-heyl-*.png"))


def test_the_bud_lesson_renders_the_window_and_computes_it_afresh(tutorial) -> None:
    root, _ = tutorial("bud-zoom.md")
    renders = sorted((root / "out" / "renders").glob("buds-point-upper-bud*.png"))
    assert renders, sorted((root / "out" / "renders").iterdir())
    for path in renders:
        _decodes(path)
    zooms = sorted((root / "out").glob("buds-point-upper-bud-*.zarr"))
    assert len(zooms) == 1, sorted((root / "out").iterdir())


def test_the_explorer_lesson_serves_a_page_that_names_the_store_as_given(tutorial) -> None:
    root, fetched = tutorial("explorer.md")
    (served,) = fetched.values()
    assert "<title>dpfractal explorer</title>" in served["page"]
    # The title shows the store as the command named it, not a path of this machine.
    assert "<b>out/buds-point.zarr</b>: 32 × 32 cells" in served["texts"]
    assert str(root) not in served["texts"]
    # (A 32 x 32 map fits one 256 px tile: its pyramid has no level beyond the map itself.)
    assert (root / "out" / "renders" / "tiles" / "index.html").is_file()


def test_the_notebook_lesson_reads_the_bud_and_writes_its_picture(tutorial) -> None:
    root, _ = tutorial("notebook.md")
    pixels = _decodes(root / "out" / "upper-bud.png")
    assert pixels.shape[0] > 1 and pixels.shape[1] > 1


def test_the_site_builds_with_warnings_as_errors(tmp_path: Path) -> None:
    site = tmp_path / "site"
    result = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)],
        cwd=ROOT,
        env=_environment(),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr
    cli = (site / "reference" / "cli.html").read_text()
    for command in ("run", "resume", "status", "verify", "render", "explore", "zoom-video"):
        assert f"dpfractal {command}" in cli
    schema = (site / "reference" / "job-schema.html").read_text()
    for key in ("resolution", "t_max", "scheduler_file", "loose_factor"):
        assert key in schema
    assert "render_frame" in (site / "reference" / "pictures-api.html").read_text()
    for page in ("kernel-performance", "trig-free"):
        assert (site / "explanation" / f"{page}.html").is_file()


def _readme_blocks(language: str) -> list[str]:
    readme = ROOT / "README.md"
    return [body.strip() for lang, _, body in fenced_blocks(readme) if lang == language]


def test_the_readme_is_at_most_250_lines() -> None:
    assert len((ROOT / "README.md").read_text().splitlines()) <= 250


def test_ci_runs_exactly_the_readme_test_command() -> None:
    setup, test = _readme_blocks("bash")[:2]
    # The quick start's first command sets up the venv, then runs and renders the main job.
    assert setup.startswith("python3 -m venv .venv && .venv/bin/pip install -e '.[test]' && ")
    assert ".venv/bin/dpfractal run " in setup and ".venv/bin/dpfractal render " in setup
    assert test == ".venv/bin/python -m pytest"
    ci = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    pytest_lines = [line for line in ci if "pytest" in line and not line.startswith("#")]
    assert pytest_lines == [test]


def test_the_readme_job_is_the_quickstart_config() -> None:
    (job,) = _readme_blocks("yaml")
    assert yaml.safe_load(job) == yaml.safe_load((ROOT / "configs" / "quickstart.yaml").read_text())


def test_every_picture_the_readme_and_docs_show_exists() -> None:
    pages = [ROOT / "README.md", *DOCS.rglob("*.md")]
    shown = 0
    for page in pages:
        for target in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", page.read_text()):
            _decodes((page.parent / target).resolve())
            shown += 1
    assert shown >= 8


def test_every_link_of_the_readme_into_the_repository_exists() -> None:
    readme = (ROOT / "README.md").read_text()
    targets = [t for t in re.findall(r"\]\(([^)#]+)[^)]*\)", readme) if "://" not in t]
    assert len(targets) >= 20
    missing = [target for target in targets if not (ROOT / target).exists()]
    assert missing == []
