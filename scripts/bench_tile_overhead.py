"""The share of a tile task's time spent outside the kernel: this tree against a baseline revision.

A tile task (`pipeline.compute.tasks.compute_task`) computes a tile's metrics and writes its
arrays and its mirror's; what is not the metrics' computation (the compile check, the store's
opening, the writes, the done marker) is overhead. Per side, fresh processes (alternating
baseline and this tree, so both meet the same moments of a shared machine) each create the
seed-10M job's store (configs/seed-10M.yaml: 3162^2 cells, tiles of 186^2 with their mirror) in
a temporary folder, run one task to load the kernels, then `--tasks` tasks spread over the plan,
one after the other, and report per task the wall seconds of the whole task and of its
computation (`TaskStats.kernel_s`). A baseline is a git revision unpacked with
`git archive REV kernels pipeline configs` into ~/.cache/dpfractal/bench-REV and put first on
PYTHONPATH; its numba cache is kept there (its kernel takes minutes to compile cold, and a
revision's sources never change), this tree's is a fresh folder per run.

    python scripts/bench_tile_overhead.py [--baseline 8003618 [REV ...]] [--tasks 12]
        [--processes 3]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def child(tasks: int, folder: Path) -> dict:
    """Per task: (whole task, computation) in wall seconds, in this process's tree."""
    import yaml

    import kernels
    from pipeline.compute import plan_job
    from pipeline.compute.tasks import compute_task
    from pipeline.config import load_job
    from pipeline.store import create_store

    spec = yaml.safe_load((Path.cwd() / "configs" / "seed-10M.yaml").read_text())
    spec["store"] = str(folder / "seed-10M.zarr")
    job = load_job(spec)
    create_store(job, kernels.KERNEL_VERSION)
    _, _, plan = plan_job(job)
    mirrored = [task for task in plan if task.mirror is not None]
    picked = mirrored[:: max(1, len(mirrored) // (tasks + 1))][: tasks + 1]
    compute_task(picked[0], job)  # loads (or compiles) the kernels: not a tile's work
    rows = []
    for task in picked[1:]:
        start = time.perf_counter()
        stats = compute_task(task, job)
        rows.append((time.perf_counter() - start, stats.kernel_s, stats.write_s))
    return {"rows": rows, "version": kernels.KERNEL_VERSION}


def unpack(revision: str) -> Path:
    """The folder holding `revision`'s kernels, pipeline and configs (unpacked once)."""
    folder = Path.home() / ".cache" / "dpfractal" / f"bench-{revision}"
    if not (folder / "pipeline").is_dir():
        folder.mkdir(parents=True, exist_ok=True)
        archive = subprocess.run(
            ["git", "-C", str(ROOT), "archive", revision, "kernels", "pipeline", "configs"],
            capture_output=True, check=True,
        ).stdout  # fmt: skip
        subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
    return folder


def run_child(path: Path, cache: Path, tasks: int, folder: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(path), "NUMBA_CACHE_DIR": str(cache)}
    command = [sys.executable, __file__, "--child", str(folder), "--tasks", str(tasks)]
    done = subprocess.run(command, env=env, capture_output=True, text=True, cwd=path)
    if done.returncode:
        raise SystemExit(f"{path}: {done.stderr.strip().splitlines()[-1]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--baseline", nargs="+", default=["8003618"],
                        help="git revisions (default 8003618)")  # fmt: skip
    parser.add_argument("--tasks", type=int, default=12, help="timed tasks per process")
    parser.add_argument("--processes", type=int, default=3, help="fresh processes per side")
    parser.add_argument("--child", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child is not None:
        print(json.dumps(child(args.tasks, args.child)))
        return
    with tempfile.TemporaryDirectory() as tmp:
        sides = {revision: unpack(revision) for revision in args.baseline} | {"this tree": ROOT}
        caches = {side: path / "numba-cache" for side, path in sides.items()}
        caches["this tree"] = Path(tmp) / "numba-cache"
        found: dict = {side: [] for side in sides}
        for k in range(args.processes):
            for side, path in sides.items():  # alternate: every side meets the same moments
                folder = Path(tempfile.mkdtemp(dir=tmp))
                found[side].append(run_child(path, caches[side], args.tasks, folder))
            print(f"process round {k + 1} of {args.processes} done", flush=True)
    print(f"\nseed-10M tiles (186 x 186 with their mirror), {args.tasks} tasks per process, "
          f"{args.processes} processes per side; wall ms per task (medians)")  # fmt: skip
    print("| side | kernel | task | kernel ms | outside the kernel ms | of which writing ms | "
          "outside share (all tasks) |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    for side, runs in found.items():
        rows = np.array([row for run in runs for row in run["rows"]])
        total, kernel, write = rows.sum(axis=0)
        medians = np.median(rows, axis=0) * 1e3
        print(f"| {side} | {runs[0]['version']} | {medians[0]:.0f} | {medians[1]:.0f} | "
              f"{np.median(rows[:, 0] - rows[:, 1]) * 1e3:.1f} | {medians[2]:.1f} | "
              f"{100 * (total - kernel) / total:.1f} % |")  # fmt: skip


if __name__ == "__main__":
    main()
