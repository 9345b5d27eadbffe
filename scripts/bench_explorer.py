"""How quickly the explorer settles after a pan or zoom, measured in a real browser, and the
server's memory.

Starts `dpfractal explore STORE --port 0 --no-browser`, opens it in Debian's headless Chromium
(Playwright, requests beyond 127.0.0.1 blocked), then zooms step by step into a named window
(the upper bud by default) and pans at the deepest step. Each step's time runs in the page from
setting the plot's ranges to the redrawn picture on screen (the server has drawn the new window
and the browser has painted it). The server's resident memory is sampled throughout.

Baseline, in the same run: the whole map loaded into memory in this process (what a viewer
without windowed reads would hold), its time and the memory it takes.

    .venv/bin/python scripts/bench_explorer.py out/seed-10M.zarr --steps 12

With --live, the live detail instead (issue 23): `explore --workers N` on the store (its live
cache, STORE.live.zarr, is removed first so nothing is served from an earlier run), then a
zoom from the whole map to a --live-width rad view at the bud's edge, timed in the page to the
provisional picture, the end of the first (quarter) pass and the full view; then --zooms quick
zooms in a row about that edge (each waiting only for its provisional picture), the server's
resident memory sampled throughout, and the tasks left on the cluster after the last.

    .venv/bin/python scripts/bench_explorer.py out/quickstart.zarr --live --workers 2

`--baseline REV` first runs the same live measurement with `pipeline/` as at that revision
(the kernels as they are), then prints the ratios; `--at θ1,θ2` centres the view elsewhere
(the island, a chaotic region).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import threading
import time
from pathlib import Path

import psutil

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from browser import (  # noqa: E402
    Outside,
    chromium,
    explorer,
    frame_box,
    open_page,
    screenshot,
    wait_for_draw,
)

SETTLE = """async ([x0, x1, y0, y1, expect]) => {
  const doc = Bokeh.documents[0];
  const plot = doc.get_model_by_name("map"), state = doc.get_model_by_name("state");
  const before = state.text, t0 = performance.now();
  plot.x_range.setv({start: x0, end: x1});
  plot.y_range.setv({start: y0, end: y1});
  await new Promise((done, fail) => {
    const drawn = () => state.text !== before && state.text.includes(expect);
    const late = t0 + 60000;
    const check = () => {
      if (drawn()) done();
      else if (performance.now() > late) fail(new Error(`not drawn: ${expect}; ${state.text}`));
      else setTimeout(check, 2);
    };
    check();
  });
  await new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)));
  return [performance.now() - t0, state.text];
}"""


def _label(window: tuple[float, float, float, float]) -> str:
    x0, x1, y0, y1 = window
    return f"view {x1 - x0:.4g} × {y1 - y0:.4g} rad"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("store", nargs="?", default="out/seed-10M.zarr")
    parser.add_argument("--zoom", default="upper-bud", help="named window to zoom into")
    parser.add_argument("--depth", type=float, default=20.0, help="zoom beyond it by this factor")
    parser.add_argument("--steps", type=int, default=12)
    parser.add_argument("--pans", type=int, default=6)
    parser.add_argument("--size", type=int, default=600)
    parser.add_argument("--screenshot", type=Path, help="write the bud's view here (PNG)")
    parser.add_argument("--live", action="store_true", help="time live detail instead")
    parser.add_argument("--live-width", type=float, default=0.02, help="rad across the view")
    parser.add_argument(
        "--baseline", help="also time the explorer's code at this git revision, for ratios"
    )
    parser.add_argument(
        "--at", help="θ1,θ2 (rad) of the live view's centre (default: the --zoom window's edge)"
    )
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--zooms", type=int, default=50)
    args = parser.parse_args()
    if args.live:
        from live_bench import bench_live

        bench_live(args)
        return

    from pipeline.pictures import open_map, read_map_info, zoom_windows

    root = open_map(args.store)
    info = read_map_info(root)
    bud = info.zooms[args.zoom]
    (p, q), (r, s) = bud.theta1, bud.theta2
    # Past the bud, into its edge: towards the upper right of the bud's window, to `depth` times
    # smaller than it; each window is shifted to stay inside the map, as the plot's bounds keep it.
    edge = (q - (q - p) / 4, r + (s - r) * 3 / 4)
    total = (info.extent.theta1[1] - info.extent.theta1[0]) / (q - p) * args.depth
    windows = [
        (*w.theta1, *w.theta2) for w in zoom_windows(info.extent, edge, total, args.steps + 1)[1:]
    ]
    outside = Outside()
    peak = {"rss": 0}
    with chromium() as browser, explorer(args.store, "--size", str(args.size)) as url:
        server = _server_process(url)
        stop = threading.Event()

        def sample() -> None:
            while not stop.is_set():
                rss = sum(p.memory_info().rss for p in [server, *server.children(True)])
                peak["rss"] = max(peak["rss"], rss)
                time.sleep(0.02)

        sampler = threading.Thread(target=sample, daemon=True)
        sampler.start()
        start = time.perf_counter()
        page = open_page(browser, url, outside, width=args.size + 420, height=args.size + 760)
        wait_for_draw(page, None, "view")
        first = time.perf_counter() - start
        rss_start = server.memory_info().rss
        zooms, pans, served = [], [], []
        for window in windows:
            ms, state = page.evaluate(SETTLE, [*window, _label(window)])
            zooms.append(ms)
            served.append(float(state.split(" in ")[1].split(" s")[0]) * 1000)
        x0, x1, y0, y1 = windows[-1]
        for k in range(1, args.pans + 1):
            shift = (x1 - x0) * 0.3 * (1 if k % 2 else -1)
            window = (x0 + shift, x1 + shift, y0, y1)
            ms, _ = page.evaluate(SETTLE, [*window, _label(window)])
            pans.append(ms)
        if args.screenshot is not None:
            _picture(page, (p, q, r, s), args.screenshot)
        stop.set()
        sampler.join()
        rss_end = server.memory_info().rss

    t0 = time.perf_counter()
    before = psutil.Process().memory_info().rss
    whole = {name: root[name].load() for name in ("flip_time", "status")}
    load_s = time.perf_counter() - t0
    load_mb = (psutil.Process().memory_info().rss - before) / 2**20
    del whole

    cells = info.shape[0] * info.shape[1]
    print(f"store: {args.store} ({info.shape[1]} x {info.shape[0]} = {cells:,} cells)")
    print(f"map on the page: {args.size} px; outside requests: {len(outside.urls)}")
    print(f"first picture after opening the page: {first:.2f} s")
    print(
        f"zoom into {args.zoom} by {args.depth:g} past it, {args.steps} steps: settled in the "
        f"browser, median {statistics.median(zooms):.0f} ms, max {max(zooms):.0f} ms "
        f"(server's draw: median {statistics.median(served):.0f} ms)"
    )
    print(
        f"pans at the deepest step ({args.pans}): median {statistics.median(pans):.0f} ms, "
        f"max {max(pans):.0f} ms"
    )
    print(
        f"server memory (RSS): {rss_start / 2**20:.0f} MB after the first picture, "
        f"peak {peak['rss'] / 2**20:.0f} MB, {rss_end / 2**20:.0f} MB at the end"
    )
    grown = (peak["rss"] - rss_start) / 2**20
    print(
        f"baseline, the whole map loaded at once: {load_s:.2f} s and {load_mb:.0f} MB more "
        f"memory; the server grew by {grown:.0f} MB over the whole sequence "
        f"({grown / max(load_mb, 1):.2f}x)"
    )
    print("zoom steps (ms):", " ".join(f"{ms:.0f}" for ms in zooms))


def _picture(page, window: tuple[float, float, float, float], path: Path) -> None:
    """The named window, a start near its middle hovered and clicked: a small PNG for the README."""
    from PIL import Image

    page.evaluate(SETTLE, [*window, _label(window)])
    left, top, width, height = frame_box(page)
    x0, x1, y0, y1 = window
    x = left + (0.62 * (x1 - x0)) / (x1 - x0) * width
    y = top + (1 - 0.35) * height
    page.mouse.move(x - 2, y - 2)
    page.mouse.move(x, y, steps=3)
    page.mouse.click(x, y)
    page.wait_for_timeout(1500)
    screenshot(page, path)
    with Image.open(path) as image:
        box = image.convert("RGB").getbbox()  # nothing to trim on white: keep it all
        small = image.convert("RGB").crop(box).quantize(colors=128)
    small.save(path, optimize=True)


def _server_process(url: str) -> psutil.Process:
    port = int(url.rsplit(":", 1)[1].strip("/"))
    for connection in psutil.net_connections("tcp"):
        if connection.laddr and connection.laddr.port == port and connection.status == "LISTEN":
            return psutil.Process(connection.pid)
    raise RuntimeError(f"no process listens on port {port}")


if __name__ == "__main__":
    main()
