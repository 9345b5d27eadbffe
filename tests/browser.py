"""A real headless Chromium (Debian's package) for the explorer's tests and its benchmark.

Driven by Playwright with `executable_path`: no browser is downloaded. Every request that
leaves 127.0.0.1 is blocked and recorded, so a page that needs the network shows it.
"""

from __future__ import annotations

import io
import os
import shutil
import signal
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import urlsplit

import numpy as np

CHROMIUM = Path("/usr/bin/chromium")
DPFRACTAL = Path(sys.executable).with_name("dpfractal")
LOCAL_HOSTS = {"127.0.0.1", "localhost"}


@dataclass
class Outside:
    """The requests a page tried to send beyond this machine (all blocked)."""

    urls: list[str] = field(default_factory=list)

    def route(self, route) -> None:
        url = route.request.url
        parts = urlsplit(url)
        if parts.scheme in ("data", "blob", "file") or parts.hostname in LOCAL_HOSTS:
            route.continue_()
        else:
            self.urls.append(url)
            route.abort()


@contextmanager
def chromium() -> Iterator[object]:
    """A headless Chromium browser (playwright's Browser)."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=str(CHROMIUM))
        try:
            yield browser
        finally:
            browser.close()


def open_page(browser, url: str, outside: Outside, width: int = 1300, height: int = 1200):
    """A page at one CSS pixel per screen pixel, with outside requests blocked, at url."""
    page = browser.new_page(viewport={"width": width, "height": height}, device_scale_factor=1)
    page.route("**/*", outside.route)
    page.goto(url)
    return page


def screenshot(page, path: Path | None = None) -> np.ndarray:
    """The page as RGB (rows top to bottom), also written to path (and $DPFRACTAL_SCREENSHOTS)."""
    from PIL import Image

    data = page.screenshot()
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
        keep = os.environ.get("DPFRACTAL_SCREENSHOTS")
        if keep:
            Path(keep).mkdir(parents=True, exist_ok=True)
            shutil.copy(path, Path(keep) / path.name)
    with Image.open(io.BytesIO(data)) as image:
        return np.asarray(image.convert("RGB"))


def frame_box(page, name: str = "map") -> tuple[int, int, int, int]:
    """(left, top, width, height) in page px of a Bokeh plot's frame, found by its model name."""
    box = page.evaluate(
        """(name) => {
          const model = Bokeh.documents[0].get_model_by_name(name);
          const view = Bokeh.index.get_one(model);
          const canvas = view.canvas_view.el.getBoundingClientRect();
          const f = view.frame.bbox;
          return [canvas.x + f.x, canvas.y + f.y, f.width, f.height];
        }""",
        name,
    )
    return tuple(round(v) for v in box)


def model_text(page, name: str) -> str:
    """The text of a Bokeh Div, found by its model name (to wait on, not to assert)."""
    return page.evaluate("(n) => Bokeh.documents[0].get_model_by_name(n).text", name)


def wait_for_draw(page, after: str | None, contains: str = "", timeout_s: float = 30) -> str:
    """Wait until the map was drawn anew (its state line changed from `after`), then painted."""
    page.wait_for_function(
        """([after, contains]) => {
          const doc = window.Bokeh && Bokeh.documents[0];
          const state = doc && doc.get_model_by_name("state");
          return state && state.text !== after && state.text.includes(contains);
        }""",
        arg=[after, contains],
        timeout=timeout_s * 1000,
    )
    # Two animation frames: the new image is on the canvas and composited.
    page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
    return model_text(page, "state")


@contextmanager
def serving(
    argv: list[str], cwd: Path | None = None, env: dict[str, str] | None = None
) -> Iterator[str]:
    """A command that starts the explorer (`--port 0 --no-browser` among its options), running
    until the block ends: yields the URL it says it serves at; SIGTERM to its group after."""
    process = subprocess.Popen(
        argv,
        cwd=cwd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        lines = []
        for line in process.stdout:
            lines.append(line)
            if line.startswith("explorer at "):
                break
        else:
            raise RuntimeError("the explorer did not start:\n" + "".join(lines))
        yield line.split()[2]
    finally:
        os.killpg(process.pid, signal.SIGTERM)
        process.wait(timeout=60)
        process.stdout.close()


@contextmanager
def explorer(store: Path | str, *options: str) -> Iterator[str]:
    """`dpfractal explore STORE --port 0 --no-browser` running; yields its URL."""
    argv = [str(DPFRACTAL), "explore", str(store), "--port", "0", "--no-browser", *options]
    with serving(argv) as url:
        yield url
