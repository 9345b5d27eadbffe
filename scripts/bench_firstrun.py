"""A newcomer's first run and the 10M seed map, end to end, this tree against a baseline revision.

Each job is one fresh `dpfractal run CONFIG` process, timed from start to exit, for this tree
and for a baseline (`git archive REV kernels pipeline`, unpacked and put first on PYTHONPATH
with this same interpreter and packages, as scripts/bench_startup.py does), the two taking
turns job by job so that a change in the machine's load touches both alike:

- `quickstart, cold`: configs/quickstart.yaml with an empty NUMBA_CACHE_DIR, so the time holds
  every compile the first run pays (once per worker at the baseline);
- `seed-10M, warm`: configs/seed-10M.yaml with the cache the first run left.

Each side runs its own revision's config file, copied into a scratch folder so that the stores
land there. Prints the wall times, the ratios and the CPU.

    .venv/bin/python scripts/bench_firstrun.py                       # both jobs, 8003618
    .venv/bin/python scripts/bench_firstrun.py --jobs quickstart --repeats 2
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_startup import LAUNCH, ROOT, baseline_tree  # noqa: E402

JOBS = {"quickstart": ("quickstart.yaml", True), "seed-10M": ("seed-10M.yaml", False)}


def config_of(revision: str | None, name: str) -> str:
    """The text of configs/NAME at a revision, or in this tree for None."""
    if revision is None:
        return (ROOT / "configs" / name).read_text()
    return subprocess.run(
        ["git", "-C", str(ROOT), "show", f"{revision}:configs/{name}"],
        capture_output=True, text=True, check=True,
    ).stdout  # fmt: skip


def cpu_model() -> str:
    """`lscpu`'s model name."""
    for line in subprocess.run(["lscpu"], capture_output=True, text=True).stdout.splitlines():
        if line.startswith("Model name:"):
            return line.split(":", 1)[1].strip()
    return "unknown"


def run_once(tree: Path, work: Path, job: str, cache: Path, cold: bool) -> float:
    """Seconds of one `dpfractal run` of `job` in `work`, on a fresh store (and cache if cold)."""
    shutil.rmtree(work / "out", ignore_errors=True)
    if cold:
        shutil.rmtree(cache, ignore_errors=True)
    cache.mkdir(parents=True, exist_ok=True)
    env = os.environ | {"NUMBA_CACHE_DIR": str(cache), "PYTHONPATH": str(tree)}
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-c", LAUNCH, "run", f"configs/{JOBS[job][0]}"],
        cwd=work, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        sys.exit(f"{job} at {tree}: exit {done.returncode}: {done.stderr.strip()[-500:]}")
    return seconds


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--baseline", default="8003618", help="git revision to compare with")
    parser.add_argument(
        "--jobs", default=",".join(JOBS), help="comma-separated, of: " + ", ".join(JOBS)
    )
    parser.add_argument("--repeats", type=int, default=1, help="runs of each job per tree")
    options = parser.parse_args()
    jobs = options.jobs.split(",")
    unknown = sorted(set(jobs) - set(JOBS))
    if unknown:
        parser.error(f"--jobs: unknown {', '.join(unknown)}; known: {', '.join(JOBS)}")
    scratch = Path(tempfile.mkdtemp(prefix="dpfractal-firstrun-"))
    sides = {
        "this tree": (ROOT, None),
        options.baseline: (baseline_tree(options.baseline), options.baseline),
    }
    works = {}
    for name, (tree, revision) in sides.items():
        work = scratch / name.replace(" ", "-")
        (work / "configs").mkdir(parents=True)
        for file, _ in JOBS.values():
            (work / "configs" / file).write_text(config_of(revision, file))
        works[name] = (tree, work, work / "numba-cache")
    print(f"CPU: {cpu_model()}, {os.cpu_count()} cores; load average {os.getloadavg()[0]:.2f}")
    times: dict[str, dict[str, list[float]]] = {job: {name: [] for name in sides} for job in jobs}
    for job in jobs:
        for _ in range(options.repeats):
            for name, (tree, work, cache) in works.items():
                seconds = run_once(tree, work, job, cache, cold=JOBS[job][1])
                times[job][name].append(seconds)
                print(f"  {job:<11} {name:<10} {seconds:8.1f} s", flush=True)
    print(f"\n  {'job':<22}{'this tree':>10}{options.baseline:>10}{'speed-up':>10}")
    for job in jobs:
        new = statistics.median(times[job]["this tree"])
        old = statistics.median(times[job][options.baseline])
        label = f"{job}, {'cold' if JOBS[job][1] else 'warm'}"
        print(f"  {label:<22}{new:>9.1f}s{old:>9.1f}s{old / new:>9.2f}x")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    shutil.rmtree(scratch, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
