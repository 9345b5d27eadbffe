"""The live-detail timings of scripts/bench_explorer.py --live (issue 23), in a real browser."""

from __future__ import annotations

import os
import random
import re
import shutil
import statistics
import subprocess
import tempfile
import threading
import time
from pathlib import Path

import psutil
from bench_explorer import _label, _server_process
from browser import Outside, chromium, open_page, wait_for_draw

LIVE = """async ([x0, x1, y0, y1, label, timeout, full]) => {
  const doc = Bokeh.documents[0];
  const plot = doc.get_model_by_name("map"), state = doc.get_model_by_name("state");
  const t0 = performance.now();
  plot.x_range.setv({start: x0, end: x1});
  plot.y_range.setv({start: y0, end: y1});
  const wait = (ready) => new Promise((done, fail) => {
    const check = () => {
      const text = state.text;
      if (text.includes(label) && ready(text)) done(performance.now() - t0);
      else if (performance.now() - t0 > timeout) fail(new Error(`timed out: ${text}`));
      else setTimeout(check, 5);
    };
    check();
  });
  const complete = (t) => t.includes("live detail complete");
  const provisional = await wait((t) => t.includes("provisional") || complete(t));
  if (!full) return [provisional, null, null, state.text];
  const quarter = await wait((t) => /first pass (\\d+)\\/\\1,/.test(t) || complete(t));
  const whole = await wait(complete);
  return [provisional, quarter, whole, state.text];
}"""


def _measure(args, store: Path, view, edge, argv_env: tuple[Path | None, dict | None]) -> dict:
    """One explorer's figures: the zoom's three times, the quick zooms, memory, the last state."""
    from browser import DPFRACTAL, serving

    from pipeline.explorer.cache import live_cache_path

    cache = live_cache_path(store)
    if cache is not None and cache.exists():
        shutil.rmtree(cache)  # nothing served from an earlier run
    cwd, env = argv_env
    options = ("--size", str(args.size), "--workers", str(args.workers))
    argv = [str(DPFRACTAL), "explore", str(store), "--port", "0", "--no-browser", *options]
    outside = Outside()
    peak = {"server": 0}
    with chromium() as browser, serving(argv, cwd=cwd, env=env) as url:
        server = _server_process(url)
        stop = threading.Event()

        def sample() -> None:
            while not stop.is_set():
                peak["server"] = max(peak["server"], server.memory_info().rss)
                time.sleep(0.05)

        threading.Thread(target=sample, daemon=True).start()
        page = open_page(browser, url, outside, width=args.size + 420, height=args.size + 760)
        wait_for_draw(page, None, "view")
        time.sleep(2.0)  # a user reads the whole map before zooming: the workers start meanwhile
        rss_start = server.memory_info().rss
        prov, quarter, full, state = page.evaluate(LIVE, [*view, _label(view), 600000, True])
        rng = random.Random(23)
        quick = []
        for _ in range(args.zooms):
            width = args.live_width * 10 ** rng.uniform(-3, 0)
            x = edge[0] + rng.uniform(-1, 1) * args.live_width
            y = edge[1] + rng.uniform(-1, 1) * args.live_width
            w = (x - width / 2, x + width / 2, y - width / 2, y + width / 2)
            quick.append(page.evaluate(LIVE, [*w, _label(w), 60000, False])[0])
        time.sleep(1.0)
        last = page.evaluate("() => Bokeh.documents[0].get_model_by_name('state').text")
        stop.set()
        rss_end = server.memory_info().rss
    return {
        "provisional": prov / 1000,
        "quarter": quarter / 1000,
        "full": full / 1000,
        "state": state,
        "quick": quick,
        "rss": (rss_start, peak["server"], rss_end),
        "last": last,
        "outside": len(outside.urls),
    }


def _baseline(revision: str, folder: Path) -> tuple[Path, dict]:
    """(cwd, env) that run `dpfractal` with `pipeline/` as at `revision` (kernels as now, so
    numba's cache stays warm: the kernels are the same)."""
    root = Path(__file__).resolve().parents[1]
    archive = subprocess.run(
        ["git", "-C", str(root), "archive", revision, "pipeline"], capture_output=True, check=True
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
    return folder, os.environ | {"PYTHONPATH": str(folder)}


def bench_live(args) -> None:
    from pipeline.pictures import open_map, read_map_info

    store = Path(args.store).resolve()
    info = read_map_info(open_map(store))
    zoom = info.zooms.get(args.zoom, info.extent)
    (p, q), (r, s) = zoom.theta1, zoom.theta2
    edge = (q - (q - p) / 4, r + (s - r) * 3 / 4)
    if args.at is not None:
        x, y = (float(v) for v in args.at.split(","))
        edge = (x, y)
    half = args.live_width / 2
    view = (edge[0] - half, edge[0] + half, edge[1] - half, edge[1] + half)
    runs = {}
    with tempfile.TemporaryDirectory() as folder:
        if args.baseline:
            runs[args.baseline] = _measure(
                args, store, view, edge, _baseline(args.baseline, Path(folder))
            )
        runs["this tree"] = _measure(args, store, view, edge, (None, None))
    model = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    cpu = next(
        (line.split(":", 1)[1].strip() for line in model.splitlines() if "Model name" in line), "?"
    )
    print(f"store: {store} ({info.shape[1]} x {info.shape[0]} cells, t_max {info.t_max:g} s)")
    print(f"CPU: {cpu}; load average at the end: {psutil.getloadavg()}")
    print(f"view: {args.size} px, {args.live_width:g} rad across at {edge}, {args.workers} workers")
    for name, run in runs.items():
        print(f"{name}:")
        print(
            f"  after the zoom: provisional picture {run['provisional'] * 1000:.0f} ms, first "
            f"(quarter-resolution) pass {run['quarter']:.2f} s, full view {run['full']:.2f} s"
        )
        print(f"  ({run['state']})")
        print(f"  server's side: {_phases(run['state'])}")
        quick = run["quick"]
        print(
            f"  {args.zooms} quick zooms: provisional picture median "
            f"{statistics.median(quick):.0f} ms, max {max(quick):.0f} ms"
        )
        start, peak, end = (x / 2**20 for x in run["rss"])
        print(
            f"  server memory (RSS): {start:.0f} MB after the first picture, peak {peak:.0f} MB,"
            f" {end:.0f} MB at the end; outside requests: {run['outside']}"
        )
        print(f"  last view's state 1 s after the last zoom: {run['last']}")
    if args.baseline:
        old, new = runs[args.baseline], runs["this tree"]
        ratios = ", ".join(
            f"{what} {old[key] / new[key]:.1f}x"
            for what, key in (
                ("provisional", "provisional"),
                ("first pass", "quarter"),
                ("full view", "full"),
            )
        )
        median = statistics.median(old["quick"]) / statistics.median(new["quick"])
        print(f"speed-up against {args.baseline}: {ratios}, quick zooms {median:.1f}x")


def _phases(state: str) -> str:
    """The server's own timings in a complete view's state line (first pass, whole view)."""
    first = re.search(r"first pass in ([0-9.]+) s", state)
    whole = re.search(r"complete: (\d+) tiles .* in ([0-9.]+) s", state)
    if whole is None:
        return "not complete"
    part = f"first pass {first.group(1)} s, " if first else ""
    return f"{part}{whole.group(1)} tiles in {whole.group(2)} s from the zoom's draw"
