"""How long the first commands take: `--help`, a config error, a missing store, `status` of a
small store, and a small job (32 x 32 cells, t_max 0.5 s) with the default cluster settings,
each a fresh `dpfractal` process, for this tree and a baseline revision in one run.

    python scripts/bench_startup.py                  # this tree against 8003618, 3 runs each
    python scripts/bench_startup.py --runs 5 --phases

The baseline is `git archive REV kernels pipeline` unpacked into a folder under the temporary
directory and put first on PYTHONPATH, with this same interpreter and packages. The folder is
kept between runs of the script, so numba's cache beside its kernels survives: each tree's
kernels are compiled once, by an untimed warm-up job, and every timed job then loads them from
that cache, as a user's second job does. --cold empties the cache first (NUMBA_CACHE_DIR) and
times the compile too. --phases also splits this tree's small job into its parts, in-process.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SMALL_JOB = """\
physics: {model: point}
flip: {t_max: 0.5}
grid: {theta1: [-pi, pi], theta2: [-pi, pi], resolution: [32, 32]}
store: small.zarr
"""
# `resolutoin`: the misspelt key of the issue.
MISSPELT = SMALL_JOB.replace("resolution", "resolutoin")
# Runs the command line of the tree first on PYTHONPATH as its console script does: `entry()`
# where the tree has one, else `sys.exit(main())` (8003618's script).
LAUNCH = (
    "import sys, pipeline.cli as cli; "
    "cli.entry() if hasattr(cli, 'entry') else sys.exit(cli.main(sys.argv[1:]))"
)


def baseline_tree(revision: str) -> Path:
    """The baseline's kernels and pipeline, unpacked once into a folder kept for reuse."""
    commit = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "--short", revision],
        capture_output=True, text=True, check=True,
    ).stdout.strip()  # fmt: skip
    tree = Path(tempfile.gettempdir()) / f"dpfractal-bench-{commit}"
    if not (tree / "pipeline" / "cli").is_dir():
        tree.mkdir(parents=True, exist_ok=True)
        archive = subprocess.run(
            ["git", "-C", str(ROOT), "archive", commit, "kernels", "pipeline"],
            capture_output=True, check=True,
        ).stdout  # fmt: skip
        subprocess.run(["tar", "-x", "-C", str(tree)], input=archive, check=True)
    return tree


def dpfractal(tree: Path, args: list[str], cwd: Path, env: dict[str, str]) -> float:
    """Seconds one `dpfractal ARGS` process takes, start to exit, with `tree` first on the path."""
    start = time.perf_counter()
    subprocess.run(
        [sys.executable, "-c", LAUNCH, *args],
        cwd=cwd,
        env=env | {"PYTHONPATH": str(tree)},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        check=False,
    )
    return time.perf_counter() - start


def which_tree(tree: Path, env: dict[str, str]) -> str:
    """Where `pipeline` is imported from with `tree` on PYTHONPATH (a check of the setup)."""
    return subprocess.run(
        [sys.executable, "-c", "import pipeline; print(pipeline.__file__)"],
        env=env | {"PYTHONPATH": str(tree)}, capture_output=True, text=True, check=True,
        cwd=tempfile.gettempdir(),  # not the repository: `python -c` puts the cwd first
    ).stdout.strip()  # fmt: skip


COMMANDS = {
    "--help": ["--help"],
    "run --help": ["run", "--help"],
    "config error": ["run", "misspelt.yaml"],
    "missing store": ["status", "nothing.zarr"],
    "status (32² store)": ["status", "small.zarr"],
    "32² job, defaults": ["run", "small.yaml"],
}


def prepare(tree: Path, work: Path, env: dict[str, str]) -> None:
    """The configs in `work`, and one untimed job (numba compiles there on an empty cache)."""
    work.mkdir(parents=True, exist_ok=True)
    (work / "small.yaml").write_text(SMALL_JOB)
    (work / "misspelt.yaml").write_text(MISSPELT)
    shutil.rmtree(work / "small.zarr", ignore_errors=True)
    warm_up = dpfractal(tree, ["run", "small.yaml"], work, env)
    print(f"  warm-up job (numba compiles here on an empty cache): {warm_up:.1f} s")


def measure(
    trees: dict[str, tuple[Path, Path]], runs: int, env: dict[str, str]
) -> dict[str, dict[str, float]]:
    """Median seconds of each command over `runs` fresh processes, per tree. The trees take
    turns command by command, so a change in the machine's load touches both alike.
    """
    times: dict[str, dict[str, list[float]]] = {
        name: {command: [] for command in COMMANDS} for name in trees
    }
    for _ in range(runs):
        for command, args in COMMANDS.items():
            for name, (tree, work) in trees.items():
                if command.startswith("32²"):  # a fresh store each time
                    shutil.rmtree(work / "small.zarr", ignore_errors=True)
                times[name][command].append(dpfractal(tree, args, work, env))
    return {
        name: {command: statistics.median(values) for command, values in commands.items()}
        for name, commands in times.items()
    }


PHASES = textwrap.dedent(
    """
    import time, sys
    t = time.perf_counter()
    def lap(what):
        global t
        now = time.perf_counter(); print(f"  {what:<44} {now - t:6.2f} s"); t = now
    import pipeline.cli
    lap("import pipeline.cli")
    from pipeline.config import load_job
    job = load_job(sys.argv[1])
    lap("read and validate the config (pydantic, yaml)")
    import kernels
    lap("import the kernels (numba)")
    from pipeline.compute import run_job
    from pipeline.compute.cluster import choose_cluster, local_cluster
    lap("import the compute code (zarr, the metrics)")
    chosen = choose_cluster(job.cluster, [job])
    lap(f"workers: auto -> {chosen.workers} (estimate the work)")
    from pipeline.compute.warmup import job_kernels, warm_up
    warm_up(job_kernels(job))
    lap("register numba's library, look in its cache")
    import numpy as np
    kernels.flip_times(np.array([2.0]), np.array([2.0]), t_max=0.5)
    lap("first kernel call (load the cached kernel)")
    run_job(job)
    lap("create the store and compute 1,024 cells here")
    from distributed import Client
    lap("import distributed (only for a cluster)")
    with local_cluster(2) as cluster, Client(cluster) as client:
        lap("start a LocalCluster of 2 (preload included)")
        client.run(lambda: kernels.flip_times(np.array([2.0]), np.array([2.0]), t_max=0.5))
        lap("workers' first kernel call (their cache load)")
    lap("close the LocalCluster")
    """
)


def phases(work: Path, env: dict[str, str]) -> None:
    """This tree's small job split into its parts, in one fresh process."""
    shutil.rmtree(work / "small.zarr", ignore_errors=True)
    subprocess.run(
        [sys.executable, "-c", PHASES, "small.yaml"],
        cwd=work, env=env | {"PYTHONPATH": str(ROOT)}, check=True,
    )  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", default="8003618", help="git revision to compare with")
    parser.add_argument("--runs", type=int, default=3, help="timed runs of each command")
    parser.add_argument("--cold", action="store_true", help="start from an empty numba cache")
    parser.add_argument("--phases", action="store_true", help="split this tree's small job")
    options = parser.parse_args()
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)
    scratch = Path(tempfile.mkdtemp(prefix="bench-startup-"))
    if options.cold:
        env["NUMBA_CACHE_DIR"] = str(scratch / "numba-cache")
    trees = {
        "this tree": (ROOT, scratch / "this-tree"),
        options.baseline: (baseline_tree(options.baseline), scratch / "baseline"),
    }
    for name, (tree, work) in trees.items():
        print(f"{name}: pipeline from {which_tree(tree, env)}")
        prepare(tree, work, env)
    figures = measure(trees, options.runs, env)
    print(f"\nmedian of {options.runs} fresh processes each (s), the trees taking turns:")
    print(f"  {'':<22}{'this tree':>10}{options.baseline:>10}{'ratio':>8}")
    for command, now in figures["this tree"].items():
        before = figures[options.baseline][command]
        print(f"  {command:<22}{now:>10.2f}{before:>10.2f}{now / before:>8.2f}")
    if options.phases:
        print("\nthis tree's 32² job, part by part (one process):")
        phases(scratch / "this-tree", env)
    shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    main()
