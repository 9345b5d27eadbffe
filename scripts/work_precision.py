"""Work against precision of the candidate integrators, each in the kernel's SIMD lanes.

For each setting of scripts/check_accuracy.py (its cached scipy DOP853 reference at rtol 1e-12
and 1e-13, chaos-limited points excluded), each candidate pair of scripts/rk_tableaus.py
(checked first: row sums, weights, order conditions; scripts/rk_lanes.py) and each tolerance
(rtol = atol), the lane loop of kernels/flip_core.py is compiled around the candidate's step
and run on the reference's points, all integrated (no island or mirror shortcut). Printed per
row: RHS evaluations, accepted and rejected steps per cell, CPU microseconds per cell (best of
`--repeat`, single thread) and agreement with the reference (same verdict and flip time within
0.01 s, as a fraction of the well-conditioned points; the bar is 99.9 %). The summary gives, per
candidate, the loosest tolerance of the grid whose agreement is 100 % there and at the next
tighter tolerance too (the margin), and its cost against the first candidate's (DP5 unless
`--methods` says otherwise).

    python scripts/work_precision.py [--setting point-second] [--methods dp5,vern7]

The same question for the right-hand side rather than the tableau (Verner 7(6) on (cos, sin,
omega) per arm, or with a cheaper sincos, in the real lanes with their interpolant) is
scripts/bench_trig.py's; docs/explanation/trig-free.md has its figures.
"""

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import rk_lanes  # noqa: E402
from check_accuracy import SETTINGS, reference  # noqa: E402

POINTS = {"point-second": 2000, "point-first": 1000, "rod-either": 1000}
TOLS = (1e-8, 3e-9, 1e-9, 3e-10, 1e-10, 3e-11, 1e-11, 3e-12)


def run(name, setting, a, b, tol, repeat, controller=()):
    """(flip times, accepted, rejected steps per cell, CPU s per cell) of one candidate."""
    physics, flip = SETTINGS[setting]
    core = rk_lanes.lane_core(name, *controller)
    tau = physics.time_scale()
    pend = flip["pendulum"]
    args = (
        physics.coefficients(), float(flip["t_max"]), pend in ("first", "either"),
        pend in ("second", "either"), float(flip.get("flip_angle", math.pi)), tol, tol,
        1e-2 * tau, 0.25 * tau,
    )  # fmt: skip
    best = math.inf
    for _ in range(repeat):
        out = np.empty(a.size)
        counts = np.zeros(2, np.int64)
        t0 = time.process_time()
        core(a, b, out, counts, *args)
        best = min(best, time.process_time() - t0)
    return out, counts[0] / a.size, counts[1] / a.size, best / a.size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--setting", default="all", choices=["all", *POINTS])
    parser.add_argument(
        "--methods", default=",".join(rk_lanes.TABLEAUS), help="the first is the baseline"
    )
    parser.add_argument("--tols", default=",".join(f"{t:g}" for t in TOLS))
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--pi", action="store_true", help="PI step-size controller")
    parser.add_argument("--fac-max", type=float, default=5.0, help="largest step growth")
    parser.add_argument("--safety", type=float, default=0.9, help="controller safety factor")
    parser.add_argument("--cache", type=Path, default=Path.home() / ".cache" / "dpfractal")
    args = parser.parse_args()
    methods = args.methods.split(",")
    tols = [float(t) for t in args.tols.split(",")]
    controller = (args.pi, args.fac_max, args.safety)
    for name in methods:
        r = rk_lanes.check(name)
        print(f"{name:7s} tableau checked: " + ", ".join(f"{k} {v:.1e}" for k, v in r.items()))
    settings = list(POINTS) if args.setting == "all" else [args.setting]
    for setting in settings:
        a, b, t_ref, good, _ = reference(setting, POINTS[setting], 1, 2, args.cache)
        print(f"\n{setting}: {a.size} points, {good.sum()} well-conditioned")
        print(f"{'method':7s} {'tol':>7s} {'RHS/cell':>9s} {'acc':>7s} {'rej':>6s} "
              f"{'us/cell':>8s} {'agree %':>8s}")  # fmt: skip
        rows = {}
        for name in methods:
            run(name, setting, a[:8], b[:8], 1e-8, 1, controller)  # compile outside the timing
            per = rk_lanes.evaluations_per_step(name)
            for tol in tols:
                got, acc, rej, sec = run(name, setting, a, b, tol, args.repeat, controller)
                same = np.isinf(got) == np.isinf(t_ref)
                finite = np.where(np.isinf(got), 0.0, got)
                close = np.isinf(t_ref) | (np.abs(finite - t_ref) < 0.01)
                rate = np.mean((same & close)[good])
                rows[name, tol] = (per * (acc + rej), sec, rate)
                print(f"{name:7s} {tol:7.0e} {per * (acc + rej):9.0f} {acc:7.1f} {rej:6.1f} "
                      f"{1e6 * sec:8.1f} {100 * rate:8.3f}")  # fmt: skip
        print(f"\n{setting}: loosest grid tolerance with 100 % there and one step tighter")
        base = None
        for name in methods:
            ok = [
                t for i, t in enumerate(tols[:-1])
                if rows[name, t][2] == 1.0 and rows[name, tols[i + 1]][2] == 1.0
            ]  # fmt: skip
            if not ok:
                print(f"{name:7s} none in the grid")
                continue
            evals, sec, _ = rows[name, ok[0]]
            base = base or (evals, sec)
            print(f"{name:7s} tol {ok[0]:7.0e}  {evals:7.0f} RHS/cell "
                  f"({base[0] / evals:.2f}x fewer)  {1e6 * sec:7.1f} us/cell "
                  f"({base[1] / sec:.2f}x faster)")  # fmt: skip


if __name__ == "__main__":
    main()
