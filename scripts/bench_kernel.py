"""Kernel compile time and throughput: this tree's kernels against a baseline revision's, one run.

The baseline is a git revision (default 8003618, kernel 2.2.0) unpacked with
`git archive REV kernels` into a temporary folder and put first on PYTHONPATH of its child
processes; this tree's kernels run in the same way, one after the other, so both meet the same
machine. Every figure is CPU time of a single-threaded process (other load on a shared machine
disturbs it less than wall time; wall time is shown beside the compile times).

- Compile: each public kernel (`flip_times` with its dense output and crossing search,
  `chaos_indicators`, `simulate`; the certainty metric runs `flip_times` again) called first in a
  fresh process with an empty NUMBA_CACHE_DIR (cold: numba compiles), then in a second fresh
  process with that cache (warm: numba loads).
- Lanes, warm: per flip rule (second, first, either) on a mirror-symmetric sub-grid of the seed
  map (point masses, t_max = 25 s, 3162^2 cell centres over [-pi, pi]^2, every `stride`-th
  cell, island included) the lane core on the integrated cells (outside the island, one of each
  mirror pair) at the kernel's default tolerance: points/s per core of the sub-grid, accepted
  and rejected steps and RHS evaluations per integrated cell (from a second, counting run),
  RHS evaluations/s and the floating-point rate as a fraction of the core's peak
  (`peak_flops`); `either` for rods with g = l = 1 over 100 s (the issue's hard case), through
  `flip_times`; the chaos indicators per cell (`chaos_indicators`, every `--chaos-stride`-th
  cell). Several fresh processes per side (`--processes`); the table shows medians.

    python scripts/bench_kernel.py [--baseline 8003618] [--stride 17] [--repeat 3]
        [--processes 3] [--chaos-stride 4] [--chaos-only] [--compile-only]

`--chaos-only` measures the chaos kernel alone (its compile and its cells/s); `--compile-only`
prints the compile table alone.
"""

import argparse
import hashlib
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

import kernels  # noqa: E402  (the child's own: the baseline's or this tree's, by PYTHONPATH)

PHYSICS = kernels.Pendulum(model="point", g=9.81, length=1.0, mass=1.0)
ROD = kernels.Pendulum(model="rod", g=1.0, length=1.0, mass=1.0)
N = 3162
RULES = ("second", "first", "either")
COMPILED = ("flip_times", "chaos_indicators", "simulate")

# Floating-point operations of one RHS evaluation, counted on its source with an FMA as 2 and a
# division or square root as 1, per kernel version of a side. 2.2.0 (dynamics.accelerations on
# angles): each trig.sincos 43 (reduction 9, z 1, sine polynomial 13, cosine 15, quadrant 5),
# sin/cos of the difference 6, the two right-hand sides 1 + 5 + 5, the inverse determinant 4,
# the two solves 8: 115. 2.3.0 (dynamics.circle_accelerations on (cos, sin, omega), no sincos):
# the difference 6, B cos 1, right-hand sides 10, inverse determinant 4, solves 8, and the
# rates of (cos, sin) 4: 33.
RHS_FLOPS = {"2.2.0": 115, "2.3.0": 33}
# Components per lane, and the work per step outside the stage sums that 2.3.0 adds: per arm the
# tangential error 3 and the projection onto the unit circle 10.
COMPONENTS = {"2.2.0": 4, "2.3.0": 6}
EXTRA = {"2.2.0": 0, "2.3.0": 26}


def step_flops(watched: int, version: str) -> int:
    """Floating-point operations of one Verner 7(6) step attempt besides its RHS evaluations.

    Each stage value and the new state: a weighted sum of k terms and the update, 2k + 1 per
    component; the error: 2k per component; the scaled norm 16 + 4; controller and step
    bookkeeping 8; the near-the-top test 4 per watched pendulum; `EXTRA`.
    """
    from rk_lanes import exact

    t = exact("vern7")
    n = COMPONENTS[version]
    rows = [sum(1 for j in range(1, i) if t["a"].get((i, j), 0)) for i in range(2, t["stages"])]
    if not t["fsal"]:
        rows.append(sum(1 for j in range(1, t["stages"]) if t["a"].get((t["stages"], j), 0)))
    nb = sum(1 for w in t["b"].values() if w)
    ne = sum(1 for j in range(1, t["stages"] + 1) if t["b"].get(j, 0) != t["bhat"].get(j, 0))
    stage_sums = sum(n * (2 * k + 1) for k in rows) + n * (2 * nb + 1) + n * 2 * ne
    return stage_sums + 20 + 8 + 4 * watched + EXTRA[version]


def peak_flops() -> tuple[float, str]:
    """This core's peak double-precision rate (flop/s) and how it was found.

    Peak = FMA units x vector width (doubles) x 2 (an FMA is two operations) x clock. The clock
    is /proc/cpuinfo's "cpu MHz" (a VM's nominal clock; turbo would raise it, the AVX-512
    licence lower it). The width: 8 doubles where the CPU has avx512f (the kernels compile with
    512-bit vectors there, kernels/jit.py), else 4 with avx2. FMA units cannot be read from
    /proc/cpuinfo: 2 for AMD's Zen cores (two 256-bit FMA pipes) and for the server cores that
    have AMX and AVX512-FP16 (Sapphire Rapids and later), else 1.
    """
    info = Path("/proc/cpuinfo").read_text()
    mhz = float(next(line.split(":")[1] for line in info.splitlines() if "cpu MHz" in line))
    flags = next(line for line in info.splitlines() if line.startswith("flags")).split()
    vendor = next(line for line in info.splitlines() if line.startswith("vendor_id"))
    width = 8 if "avx512f" in flags else 4 if "avx2" in flags else 2
    units = 2 if {"amx_tile", "avx512_fp16"} <= set(flags) or "AuthenticAMD" in vendor else 1
    peak = units * width * 2 * mhz * 1e6
    how = f"{units} FMA units x {width} doubles x 2 x {mhz:.0f} MHz = {peak / 1e9:.1f} GFLOP/s"
    return peak, how


def seed_subgrid(stride: int) -> tuple[np.ndarray, np.ndarray]:
    """Cell centres (i, j) = offset + stride * k of the seed grid, closed under mirroring."""
    offset = ((N - 1) % stride) * (1 if (N - 1) % stride % 2 == 0 else 0) // 2
    if (2 * offset - (N - 1)) % stride:
        raise SystemExit(f"stride {stride} has no mirror-symmetric offset on {N} cells")
    idx = np.arange(offset, N, stride)
    step = 2 * math.pi / N
    centres = (idx + 0.5 - N / 2) * step
    a, b = np.meshgrid(centres, centres)
    return a.ravel(), b.ravel()


def timed(fn, *args, **kw):
    t0 = time.process_time()
    out = fn(*args, **kw)
    return out, time.process_time() - t0


# --- in a child process: the kernels on PYTHONPATH ------------------------------------------


def child_compile(names: tuple[str, ...]) -> dict:
    """CPU and wall seconds of each named kernel's first call in this process (tiny inputs)."""
    a, b = np.array([2.0, 1.0, -2.5]), np.array([2.5, -1.0, 2.9])
    calls = {
        "flip_times": lambda: kernels.flip_times(a, b, t_max=2.0, with_states=True),
        "chaos_indicators": lambda: kernels.chaos_indicators(a, b, t_max=1.0),
        "simulate": lambda: kernels.simulate(a, b, np.array([0.5, 1.0])),
    }
    found = {}
    for name in names:
        wall, cpu = time.perf_counter(), time.process_time()
        calls[name]()
        found[name] = {"cpu": time.process_time() - cpu, "wall": time.perf_counter() - wall}
    return found


def lanes(a, b, rule, count):
    """(flip times, CPU s, per-cell [accepted, rejected]) of the lane core on cells a, b."""
    from kernels.flip_core import flip_times_core

    tau = PHYSICS.time_scale()
    tol = kernels.default_tolerance(rule)
    out = np.empty(a.size)
    states = np.empty((a.size, len(kernels.STATE_FIELDS)))
    no_start = np.empty((0, len(kernels.STATE_FIELDS)))
    steps = np.zeros((a.size if count else 0, 2), dtype=np.int64)
    w1, w2 = rule in ("first", "either"), rule in ("second", "either")
    args = (out, states, no_start, PHYSICS.coefficients(), 25.0, w1, w2, math.pi, tol, tol)
    _, sec = timed(flip_times_core, a, b, *args, 1e-2 * tau, 0.25 * tau, steps)
    return out, sec, steps.sum(axis=0) / max(a.size, 1)


def child_chaos(stride: int, chaos_stride: int) -> dict:
    """Chaos indicators per cell (cells/s) of every `chaos_stride`-th cell of the sub-grid."""
    a, b = seed_subgrid(stride)
    kernels.chaos_indicators(a[:8], b[:8], PHYSICS, t_max=1.0)
    pick = slice(0, a.size, chaos_stride)
    _, sec = timed(kernels.chaos_indicators, a[pick], b[pick], PHYSICS, t_max=25.0)
    return {"chaos": a[pick].size / sec, "version": kernels.KERNEL_VERSION}


def child_lanes(stride: int, repeat: int, chaos_stride: int) -> dict:
    """Per flip rule: the fastest of `repeat` runs (CPU s) and step counts; rods; chaos."""
    from kernels.starts import mirror_unique

    a, b = seed_subgrid(stride)
    found = {}
    for rule in RULES:
        todo = ~kernels.never_flips(a, b, PHYSICS, pendulum=rule)
        ua, ub, _ = mirror_unique(a[todo], b[todo])
        lanes(ua[:8], ub[:8], rule, True)  # compiled already; loads outside the timing
        best = min(lanes(ua, ub, rule, False)[1] for _ in range(repeat))
        got, _, (acc, rej) = lanes(ua, ub, rule, True)
        found[rule] = dict(cells=int(a.size), integrated=int(ua.size), sec=best,
                           acc=float(acc), rej=float(rej),
                           digest=hashlib.sha256(got.tobytes()).hexdigest())  # fmt: skip
    rods = dict(t_max=100.0, pendulum="either")
    kernels.flip_times(a[:8], b[:8], ROD, **rods)
    pick = slice(0, a.size, 4)
    _, sec = timed(kernels.flip_times, a[pick], b[pick], ROD, **rods)
    found["rod_either_100"] = a[pick].size / sec
    return found | child_chaos(stride, chaos_stride)


# --- in the parent: both sides, the tables --------------------------------------------------


def run_child(path: Path, cache: Path, *args: str) -> dict:
    env = {**os.environ, "PYTHONPATH": str(path), "NUMBA_CACHE_DIR": str(cache)}
    command = [sys.executable, __file__, "--child", *args]
    done = subprocess.run(command, env=env, capture_output=True, text=True, check=True, cwd=path)
    return json.loads(done.stdout.strip().splitlines()[-1])


def compile_table(cold: dict, warm: dict) -> None:
    names = tuple(cold["new"])
    print("\ncompile, first call in a fresh process (CPU s; wall s in brackets)")
    print(f"{'kernel':18s} {'side':9s} {'cold':>17s} {'warm (cache)':>15s} {'cold ratio':>10s}")
    totals = {side: [0.0, 0.0] for side in cold}
    for name in names:
        for side in cold:
            c, w = cold[side][name], warm[side][name]
            totals[side][0] += c["cpu"]
            totals[side][1] += w["cpu"]
            ratio = cold["baseline"][name]["cpu"] / c["cpu"]
            print(f"{name:18s} {side:9s} {c['cpu']:7.1f} ({c['wall']:6.1f}) "
                  f"{w['cpu']:6.2f} ({w['wall']:5.2f}) {ratio:9.1f}x")  # fmt: skip
    for side, (c, w) in totals.items():
        ratio = totals["baseline"][0] / c
        print(f"{'all kernels':18s} {side:9s} {c:7.1f}          {w:6.2f}         {ratio:9.1f}x")


def chaos_table(runs: dict) -> None:
    """The chaos indicators' cells/s, medians over processes, and their ratio."""
    base = float(np.median([run["chaos"] for run in runs["baseline"]]))
    new = float(np.median([run["chaos"] for run in runs["new"]]))
    label = "chaos indicators, seed, 25 s (cells/s)"
    print(f"{label:48s} baseline {base:8.1f}  new {new:8.1f}  {new / base:5.2f}x")


def lanes_table(runs: dict) -> None:
    peak, how = peak_flops()
    print(f"\nlanes, warm (peak of one core: {how}; medians of {len(runs['new'])} processes)")
    print(f"{'rule':7s} {'side':9s} {'points/s':>9s} {'ratio':>6s} {'acc':>6s} {'rej':>5s} "
          f"{'RHS/cell':>8s} {'MRHS/s':>7s} {'GFLOP/s':>7s} {'of peak':>7s}")  # fmt: skip
    evaluations = 10  # Verner 7(6): right-hand sides per step attempt (verner7.EVALUATIONS)
    for rule in RULES:
        base = float(np.median([run[rule]["sec"] for run in runs["baseline"]]))
        for side, rows in runs.items():
            row = rows[0][rule]
            sec = float(np.median([run[rule]["sec"] for run in rows]))
            version = "2.3.0" if rows[0].get("version", "2.2.0") >= "2.3" else "2.2.0"
            rhs = (row["acc"] + row["rej"]) * evaluations
            attempt = step_flops(1 + (rule == "either"), version)
            flops = rhs * RHS_FLOPS[version] + (row["acc"] + row["rej"]) * attempt
            gflops = flops * row["integrated"] / sec / 1e9
            print(f"{rule:7s} {side:9s} {row['cells'] / sec:9.0f} {base / sec:5.2f}x "
                  f"{row['acc']:6.0f} {row['rej']:5.0f} {rhs:8.0f} "
                  f"{rhs * row['integrated'] / sec / 1e6:7.1f} {gflops:7.1f} "
                  f"{100 * gflops * 1e9 / peak:6.1f}%")  # fmt: skip
        same = runs["baseline"][0][rule]["digest"] == runs["new"][0][rule]["digest"]
        print(f"{rule:7s} flip times bit for bit the baseline's: {'yes' if same else 'NO'}")
    base = float(np.median([run["rod_either_100"] for run in runs["baseline"]]))
    new = float(np.median([run["rod_either_100"] for run in runs["new"]]))
    label = "either, rods g = l = 1, T = 100 s (points/s)"
    print(f"{label:48s} baseline {base:8.1f}  new {new:8.1f}  {new / base:5.2f}x")
    chaos_table(runs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--baseline", default="8003618", help="git revision (default 8003618)")
    parser.add_argument("--stride", type=int, default=17, help="sub-grid stride (default 17)")
    parser.add_argument("--repeat", type=int, default=3, help="timed runs per rule (best)")
    parser.add_argument("--processes", type=int, default=3, help="fresh processes per side")
    parser.add_argument("--chaos-stride", type=int, default=4, help="every k-th cell for chaos")
    parser.add_argument("--chaos-only", action="store_true",
                        help="only the chaos kernel: its compile and its cells/s")  # fmt: skip
    parser.add_argument("--compile-only", action="store_true", help="only the compile table")
    parser.add_argument("--json", type=Path, help="also write the raw figures here")
    parser.add_argument("--tables", type=Path, help="print the tables of a --json file, only")
    parser.add_argument("--child", nargs="*", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.tables is not None:
        saved = json.loads(args.tables.read_text())
        compile_table(saved["cold"], saved["warm"])
        (chaos_table if "second" not in saved["runs"]["new"][0] else lanes_table)(saved["runs"])
        return
    names = ("chaos_indicators",) if args.chaos_only else COMPILED
    if args.child is not None:  # one process's measurements, as JSON for the parent
        if args.child[0] == "compile":
            print(json.dumps(child_compile(tuple(args.child[1:]))))
        elif args.child[0] == "chaos":
            print(json.dumps(child_chaos(args.stride, args.chaos_stride)))
        else:
            print(json.dumps(child_lanes(args.stride, args.repeat, args.chaos_stride)))
        return
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "baseline"
        base.mkdir()
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", args.baseline, "kernels"],
                                 capture_output=True, check=True).stdout  # fmt: skip
        subprocess.run(["tar", "-x", "-C", str(base)], input=archive, check=True)
        sides = {"baseline": base, "new": ROOT}
        cold, warm = {}, {}
        for side, path in sides.items():
            cache = Path(tmp) / f"cache-{side}"
            cold[side] = run_child(path, cache, "compile", *names)
            warm[side] = run_child(path, cache, "compile", *names)
            print(f"{side}: compiled ({sum(v['cpu'] for v in cold[side].values()):.0f} CPU s)",
                  flush=True)  # fmt: skip
        a, _ = seed_subgrid(args.stride)
        print(
            f"\nbaseline {args.baseline} against this tree (kernel {kernels.KERNEL_VERSION}); "
            f"seed sub-grid {a.size} points (stride {args.stride}), single thread"
        )
        compile_table(cold, warm)
        if args.compile_only:
            return
        runs: dict = {side: [] for side in sides}
        what = "chaos" if args.chaos_only else "lanes"
        lane_args = [what, "--stride", str(args.stride), "--repeat", str(args.repeat),
                     "--chaos-stride", str(args.chaos_stride)]  # fmt: skip
        for k in range(args.processes):
            for side, path in sides.items():  # alternate: both sides meet the same moments
                found = run_child(path, Path(tmp) / f"cache-{side}", *lane_args)
                runs[side].append(found)
            print(f"lanes: process pair {k + 1} of {args.processes} done", flush=True)
        if args.json is not None:
            args.json.write_text(json.dumps({"cold": cold, "warm": warm, "runs": runs}))
        (chaos_table if args.chaos_only else lanes_table)(runs)


if __name__ == "__main__":
    main()
