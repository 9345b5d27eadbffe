"""Build Heyl's map by extension, 10 -> 100 -> 1000 -> 10,000 sqrt(l/g), timing each rung.

Prints, per rung, the wall time (the command's, LocalCluster start-up included) and the cells
still swinging before it (one of each mirror pair is integrated), then renders the map with
Heyl's colour bands and the evolution across the whole ladder.

    python scripts/heyl_ladder.py [--config configs/heyl-rods.yaml] [--workers 2] [--fresh]

The store is made afresh with --fresh, else a finished store is extended from its horizon.
"""

import argparse
import shutil
import sys
import time
from pathlib import Path

import numpy as np
import zarr

from pipeline.cli import main
from pipeline.config import load_job

RUNGS = (10.0, 100.0, 1000.0, 10000.0)


def swinging(store: Path) -> int:
    status = np.asarray(zarr.open_array(store, path="status", mode="r")[:])
    return int((status == 2).sum())


def run(args: list[str]) -> float:
    start = time.perf_counter()
    if main(args) != 0:
        sys.exit(f"failed: dpfractal {' '.join(args)}")
    return time.perf_counter() - start


def main_() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="configs/heyl-rods.yaml")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--fresh", action="store_true", help="Delete the store first.")
    options = parser.parse_args()
    job = load_job(options.config)
    store = Path(job.store)
    if options.fresh and store.exists():
        shutil.rmtree(store)
    workers = ["--workers", str(options.workers)]
    rows = []
    if not store.exists():
        rows.append((RUNGS[0], run(["run", options.config, *workers]), None))
    held = load_job(zarr.open_group(store, mode="r").attrs["config"]).flip.t_max
    for rung in RUNGS:
        if rung <= held:
            continue
        before = swinging(store)
        rows.append((rung, run(["extend", str(store), "--t-max", f"{rung:g}", *workers]), before))
    print(f"\n{store}: {job.grid.resolution[0]} x {job.grid.resolution[1]} cells")
    print(f"{'t_max':>8} {'wall s':>8} {'swinging before':>16} {'still swinging':>15}")
    history = zarr.open_group(store, mode="r").attrs["horizons"]
    swinging_now = swinging(store)
    for t_max, wall, integrated in rows:
        cells = "all" if integrated is None else f"{integrated:,}"
        last = t_max == history[-1]["t_max"]
        after = f"{swinging_now:,}" if last else ""
        print(f"{t_max:>8g} {wall:>8.1f} {cells:>16} {after:>15}")
    print("horizons:", ", ".join(f"{rung['t_max']:g}" for rung in history))
    run(["render", str(store), "--scheme", "heyl", "--size", "512"])
    run(["evolution", str(store), "--scheme", "heyl", "--spacing", "log", "--frames", "60"])


if __name__ == "__main__":
    main_()
