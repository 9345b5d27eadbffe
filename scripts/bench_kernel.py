"""Kernel throughput on the seed grid: the new kernel against the old one, in the same run.

The points are a mirror-symmetric sub-grid of the seed map (point masses, t_max = 25 s,
3162 x 3162 cell centres over [-pi, pi]^2, every `stride`-th cell), island included, so the mix
of cheap and expensive points is the full map's. For each flip rule (second, first, either):

- points/s per core of the new kernel (`kernels.flip_times`, Verner 7(6), its default
  tolerance) and of the old one (kernel 2.0.0's DP5(4) lanes, scripts/dp5_lanes.py, at its
  default tolerance) on the same integrated cells (outside the island, one of each mirror pair);
- per integrated cell: accepted and rejected steps and RHS evaluations (from a second, counting
  run: the step counter is off in the timed runs), and RHS evaluations per second per core;
- the achieved floating-point rate as a fraction of this core's peak (see `peak_flops`);
- agreement of the two kernels (same verdict, flip time within 0.01 s).

For the seed rule it also times the plain per-point loops and scipy, as before. Times are CPU
seconds of a single-threaded process, which other load on a shared machine disturbs less than
wall time; the lane comparison runs in several fresh processes (`--processes`) and shows medians,
since one process alone can land 15 % off. Compare the ratios, not the absolute figures.

    python scripts/bench_kernel.py [--stride 17] [--repeat 5] [--processes 3] [--scipy 100]
        [--loop-points 4000]
"""

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from dp5_lanes import dp5_flip_times_core  # noqa: E402
from naive import loop_flip_times, rk4_flip_times, scipy_flip  # noqa: E402
from rk_lanes import exact  # noqa: E402

import kernels  # noqa: E402
from kernels.flip_core import flip_times_core  # noqa: E402
from kernels.starts import mirror_unique  # noqa: E402
from kernels.verner7 import EVALUATIONS  # noqa: E402

PHYSICS = kernels.Pendulum(model="point", g=9.81, length=1.0, mass=1.0)
N = 3162
OLD_TOLERANCE = {"second": 5e-10, "first": 2e-11, "either": 2e-11}  # kernel 2.0.0's defaults
RULES = ("second", "first", "either")

# Floating-point operations of one RHS evaluation (dynamics.accelerations), counted on its
# source with an FMA as 2 and a division or square root as 1: each trig.sincos 43 (reduction
# 9, z 1, sine polynomial 13, cosine 15, quadrant 5), sin/cos of the difference 6, the two
# right-hand sides 1 + 5 + 5, the inverse determinant 4, the two solves 8: 115.
RHS_FLOPS = 115


def step_flops(name: str, watched: int) -> int:
    """Floating-point operations of one step attempt besides its RHS evaluations.

    Each stage value and the new state: a weighted sum of k terms and the update, 2k + 1 per
    component (4 components); the error: 2k per component; the scaled norm 16 + 4; controller
    and step bookkeeping 8; the near-the-top test 4 per watched pendulum.
    """
    t = exact(name)
    rows = [sum(1 for j in range(1, i) if t["a"].get((i, j), 0)) for i in range(2, t["stages"])]
    if not t["fsal"]:
        rows.append(sum(1 for j in range(1, t["stages"]) if t["a"].get((t["stages"], j), 0)))
    nb = sum(1 for w in t["b"].values() if w)
    ne = sum(1 for j in range(1, t["stages"] + 1) if t["b"].get(j, 0) != t["bhat"].get(j, 0))
    return sum(4 * (2 * k + 1) for k in rows) + 4 * (2 * nb + 1) + 4 * 2 * ne + 20 + 8 + 4 * watched


def peak_flops() -> tuple[float, str]:
    """This core's peak double-precision rate (flop/s) and how it was found.

    Peak = FMA units x vector width (doubles) x 2 (an FMA is two operations) x clock. The clock
    is /proc/cpuinfo's "cpu MHz" (a VM's nominal clock; turbo would raise it, the AVX-512
    licence lower it). The width: 8 doubles where the CPU has avx512f (the kernels compile with
    512-bit vectors there, kernels/jit.py), else 4 with avx2. FMA units cannot be read from
    /proc/cpuinfo: 2 is right for the server cores that have AMX and AVX512-FP16 (Sapphire
    Rapids and later: 512-bit FMA on ports 0 and 5), which the flags of this project's machine
    show (its reported model number is the hypervisor's); 1 would be right for client cores.
    """
    info = Path("/proc/cpuinfo").read_text()
    mhz = float(next(line.split(":")[1] for line in info.splitlines() if "cpu MHz" in line))
    flags = next(line for line in info.splitlines() if line.startswith("flags")).split()
    width = 8 if "avx512f" in flags else 4 if "avx2" in flags else 2
    units = 2 if {"amx_tile", "avx512_fp16"} <= set(flags) else 1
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


def lanes(core, a, b, rule, tol, count):
    """(flip times, CPU s, per-cell [accepted, rejected]) of one lane core on cells a, b."""
    tau = PHYSICS.time_scale()
    out = np.empty(a.size)
    states = np.empty((a.size, len(kernels.STATE_FIELDS)))
    no_start = np.empty((0, len(kernels.STATE_FIELDS)))
    steps = np.zeros((a.size if count else 0, 2), dtype=np.int64)
    w1, w2 = rule in ("first", "either"), rule in ("second", "either")
    args = (out, states, no_start, PHYSICS.coefficients(), 25.0, w1, w2, math.pi, tol, tol)
    _, sec = timed(core, a, b, *args, 1e-2 * tau, 0.25 * tau, steps)
    return out, sec, steps.sum(axis=0) / max(a.size, 1)


KINDS = (
    ("old DP5(4)", dp5_flip_times_core, "dp5", 6),
    ("new Verner 7(6)", flip_times_core, "vern7", EVALUATIONS),
)


def measure_rules(a: np.ndarray, b: np.ndarray, repeat: int) -> dict:
    """Per flip rule and kernel: the fastest of `repeat` runs (CPU s), step counts, agreement.

    Old and new alternate `repeat` times and each keeps its fastest run: on a shared machine a
    single run can be slowed by half by a neighbour's burst.
    """
    found = {}
    for rule in RULES:
        todo = ~kernels.never_flips(a, b, PHYSICS, pendulum=rule)
        ua, ub, _ = mirror_unique(a[todo], b[todo])
        got = {}
        tols = {name: OLD_TOLERANCE[rule] if name == "dp5" else kernels.default_tolerance(rule)
                for _, _, name, _ in KINDS}  # fmt: skip
        best = dict.fromkeys(tols, math.inf)
        for core, name in ((k[1], k[2]) for k in KINDS):
            lanes(core, ua[:8], ub[:8], rule, tols[name], True)  # compile outside the timing
        for _ in range(repeat):
            for core, name in ((k[1], k[2]) for k in KINDS):
                got[name], sec, _ = lanes(core, ua, ub, rule, tols[name], False)
                best[name] = min(best[name], sec)
        row = {"cells": int(a.size), "integrated": int(ua.size)}
        for _, core, name, _ in KINDS:
            counted, _, (acc, rej) = lanes(core, ua, ub, rule, tols[name], True)
            assert np.array_equal(counted, got[name], equal_nan=True), "counting changed a result"
            row[name] = dict(tol=tols[name], sec=best[name], acc=float(acc), rej=float(rej))
        old, new = got["dp5"], got["vern7"]
        same = np.isinf(old) == np.isinf(new)
        close = np.isinf(old) | (np.abs(old - np.where(np.isinf(new), 0, new)) < 0.01)
        row["agree"] = float(np.mean(same & close))
        found[rule] = row
    _, t_full = timed(kernels.flip_times, a, b, PHYSICS, t_max=25.0, pendulum="second")
    found["flip_times"] = a.size / t_full
    return found


def print_rules(runs: list[dict]) -> None:
    """The table: each figure the median over the processes, the ratio's range beside it."""
    peak, how = peak_flops()
    print(f"peak of one core: {how}; medians of {len(runs)} process(es)")
    print(f"{'rule':7s} {'kernel':16s} {'tol':>6s} {'points/s':>9s} {'ratio':>6s} "
          f"{'range':>11s} {'acc':>6s} {'rej':>5s} {'RHS/cell':>8s} {'MRHS/s':>7s} "
          f"{'GFLOP/s':>7s} {'of peak':>7s}")  # fmt: skip
    for rule in RULES:
        rows = [run[rule] for run in runs]
        cells, integrated = rows[0]["cells"], rows[0]["integrated"]
        ratios = [row["dp5"]["sec"] / row["vern7"]["sec"] for row in rows]
        for label, _, name, evals in KINDS:
            sec = float(np.median([row[name]["sec"] for row in rows]))
            acc, rej, tol = (rows[0][name][k] for k in ("acc", "rej", "tol"))
            rhs = (acc + rej) * evals
            flops = rhs * RHS_FLOPS + (acc + rej) * step_flops(name, 1 + (rule == "either"))
            gflops = flops * integrated / sec / 1e9
            ratio, spread = 1.0, ""
            if name == "vern7":
                ratio = float(np.median(ratios))
                spread = f"{min(ratios):.2f}-{max(ratios):.2f}x"
            print(f"{rule:7s} {label:16s} {tol:6.0e} {cells / sec:9.0f} {ratio:5.2f}x "
                  f"{spread:>11s} {acc:6.0f} {rej:5.0f} {rhs:8.0f} "
                  f"{rhs * integrated / sec / 1e6:7.1f} {gflops:7.1f} "
                  f"{100 * gflops * 1e9 / peak:6.1f}%")  # fmt: skip
        print(f"{rule:7s} {integrated} cells integrated of {cells}; old and new agree (verdict, "
              f"0.01 s) on {100 * rows[0]['agree']:.2f} %")  # fmt: skip
    rate = float(np.median([run["flip_times"] for run in runs]))
    print(f"new kernel through flip_times (island, mirror, wrapper): {rate:.0f} points/s")


def compare_rules(args: argparse.Namespace, a: np.ndarray, b: np.ndarray) -> None:
    """measure_rules in `args.processes` fresh processes, one after the other, then the table.

    Each process loads the compiled kernels at other addresses and meets the machine at another
    moment: single processes gave ratios up to 15 % apart, so the table shows medians.
    """
    if args.processes <= 1:
        print_rules([measure_rules(a, b, args.repeat)])
        return
    runs = []
    for k in range(args.processes):
        child = [sys.executable, __file__, "--child", "--stride", str(args.stride),
                 "--repeat", str(args.repeat)]  # fmt: skip
        done = subprocess.run(child, capture_output=True, text=True, check=True)
        runs.append(json.loads(done.stdout.strip().splitlines()[-1]))
        print(f"process {k + 1} of {args.processes}: seed-rule ratio "
              f"{runs[-1]['second']['dp5']['sec'] / runs[-1]['second']['vern7']['sec']:.2f}x",
              flush=True)  # fmt: skip
    print_rules(runs)


def compare_loops(a: np.ndarray, b: np.ndarray, loop_points: int, scipy_points: int) -> None:
    """The seed rule against plain per-point loops and scipy (the old DP5 tolerance)."""
    coeffs = PHYSICS.coefficients()
    angle, t_max = math.pi, 25.0
    rtol = OLD_TOLERANCE["second"]
    loop_flip_times(a[:2], b[:2], coeffs, t_max, False, True, angle, rtol, rtol)
    rk4_flip_times(a[:2], b[:2], coeffs, t_max, False, True, angle, 0.002)
    got, t_kernel = timed(kernels.flip_times, a, b, PHYSICS, t_max=t_max, pendulum="second")
    rate = {"new kernel (lanes, SIMD, island + mirror skipped)": a.size / t_kernel}
    rng = np.random.default_rng(0)
    pick = rng.choice(a.size, size=min(loop_points, a.size), replace=False)
    args = (coeffs, t_max, False, True, angle)
    loop, t_loop = timed(loop_flip_times, a[pick], b[pick], *args, rtol, rtol)
    rate["plain per-point numba loop, DP5(4) at the old tolerance"] = pick.size / t_loop
    _, t_rk4 = timed(rk4_flip_times, a[pick], b[pick], *args, 0.002)
    rate["plain per-point numba loop, RK4 dt = 0.002 s"] = pick.size / t_rk4
    few = pick[:scipy_points]
    t0 = time.process_time()
    for i in few:
        scipy_flip(a[i], b[i], coeffs, t_max, (1,), angle, rtol, rtol, max_step=np.inf)
    rate[f"scipy DOP853, rtol {rtol:g} (sample)"] = few.size / (time.process_time() - t0)
    both = np.isinf(loop) == np.isinf(got[pick])
    close = np.isinf(loop) | (np.abs(loop - np.where(np.isinf(got[pick]), 0, got[pick])) < 0.01)
    base = rate["plain per-point numba loop, DP5(4) at the old tolerance"]
    print(f"\n{'seed rule, method':58s} {'points/s':>10s} {'vs plain loop':>14s}")
    for name, r in rate.items():
        print(f"{name:58s} {r:10.0f} {r / base:13.1f}x")
    print(f"kernel vs plain loop: same verdict and flip time within 0.01 s on "
          f"{100 * np.mean(both & close):.2f} %")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--stride", type=int, default=17, help="sub-grid stride (default 17)")
    parser.add_argument("--scipy", type=int, default=100, help="points for scipy (default 100)")
    parser.add_argument("--loop-points", type=int, default=4000, help="points per plain loop")
    parser.add_argument("--repeat", type=int, default=5, help="timed runs per kernel (best)")
    parser.add_argument(
        "--processes", type=int, default=3,
        help="fresh processes for the lane comparison, medians shown (default 3)",
    )  # fmt: skip
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    a, b = seed_subgrid(args.stride)
    if args.child:  # one process's measurements, as JSON for the parent
        print(json.dumps(measure_rules(a, b, args.repeat)))
        return
    print(f"seed sub-grid: {a.size} points (stride {args.stride} of {N}^2), single thread")
    compare_rules(args, a, b)
    compare_loops(a, b, args.loop_points, args.scipy)


if __name__ == "__main__":
    main()
