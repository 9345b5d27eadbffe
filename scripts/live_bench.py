"""The live-detail timings of scripts/bench_explorer.py --live (issue 23), in a real browser."""

from __future__ import annotations

import random
import shutil
import statistics
import subprocess
import threading
import time
from pathlib import Path

import psutil
from bench_explorer import _label, _server_process
from browser import Outside, chromium, explorer, open_page, wait_for_draw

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


def bench_live(args) -> None:
    from pipeline.explorer.cache import cache_size, live_cache_path
    from pipeline.pictures import open_map, read_map_info

    store = Path(args.store)
    cache = live_cache_path(store)
    if cache is not None and cache.exists():
        shutil.rmtree(cache)
    info = read_map_info(open_map(store))
    (p, q), (r, s) = (
        info.zooms.get(args.zoom, info.extent).theta1,
        info.zooms.get(args.zoom, info.extent).theta2,
    )
    edge = (q - (q - p) / 4, r + (s - r) * 3 / 4)
    half = args.live_width / 2
    view = (edge[0] - half, edge[0] + half, edge[1] - half, edge[1] + half)
    outside = Outside()
    peak = {"server": 0}
    options = ("--size", str(args.size), "--workers", str(args.workers))
    with chromium() as browser, explorer(store, *options) as url:
        server = _server_process(url)
        stop = threading.Event()

        def sample() -> None:
            while not stop.is_set():
                peak["server"] = max(peak["server"], server.memory_info().rss)
                time.sleep(0.05)

        threading.Thread(target=sample, daemon=True).start()
        page = open_page(browser, url, outside, width=args.size + 420, height=args.size + 760)
        wait_for_draw(page, None, "view")
        rss_start = server.memory_info().rss
        prov, quarter, full, state = page.evaluate(LIVE, [*view, _label(view), 600000, True])
        rng = random.Random(23)
        quick = []
        for _ in range(args.zooms):
            width = args.live_width * 10 ** rng.uniform(-3, 0)
            x = edge[0] + rng.uniform(-1, 1) * args.live_width
            y = edge[1] + rng.uniform(-1, 1) * args.live_width
            w = (x - width / 2, x + width / 2, y - width / 2, y + width / 2)
            ms = page.evaluate(LIVE, [*w, _label(w), 60000, False])[0]
            quick.append(ms)
        time.sleep(1.0)
        last = page.evaluate("() => Bokeh.documents[0].get_model_by_name('state').text")
        stop.set()
        rss_end = server.memory_info().rss
    model = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    cpu = next(
        (line.split(":", 1)[1].strip() for line in model.splitlines() if "Model name" in line), "?"
    )
    print(f"store: {store} ({info.shape[1]} x {info.shape[0]} cells, t_max {info.t_max:g} s)")
    print(f"CPU: {cpu}; load average before the run's end: {psutil.getloadavg()}")
    print(f"view: {args.size} px, {args.live_width:g} rad across at {edge}, {args.workers} workers")
    print(
        f"after the zoom: provisional picture {prov:.0f} ms, first (quarter) pass "
        f"{quarter / 1000:.2f} s, full view {full / 1000:.2f} s"
    )
    print(f"  ({state})")
    print(
        f"{args.zooms} quick zooms: provisional picture median "
        f"{statistics.median(quick):.0f} ms, max {max(quick):.0f} ms"
    )
    print(
        f"server memory (RSS): {rss_start / 2**20:.0f} MB after the first picture, peak "
        f"{peak['server'] / 2**20:.0f} MB, {rss_end / 2**20:.0f} MB at the end"
    )
    print(f"last view's state 1 s after the last zoom: {last}")
    print(
        f"live cache: {(cache_size(store) or 0) / 2**10:.0f} KB; "
        f"outside requests: {len(outside.urls)}"
    )
