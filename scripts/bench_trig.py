"""No trig in the right-hand side (issue 21, item 3): this tree's lanes against a baseline's.

Variants, each run in the same process on the same points:

- `baseline`: a git revision's lanes (`--baseline`, default 8003618: kernel 2.2.0, which
  integrates (theta, omega) with fdlibm's sincos in every right-hand side), unpacked with
  `git archive` and imported as a package of its own (scripts/sincos_lanes.py's `lanes_at`);
- `sincos4`, `sincos3`: the baseline's lanes with a sincos of 4 or 3 polynomial terms each
  (scripts/sincos_lanes.py; worst errors 2.3e-12 and 1.8e-9); with an `f` (`sincos6f`,
  `sincos4f`) the quadrant is taken from the double n instead of an int64 conversion
  (`sincos6f` is the baseline's sincos to the bit, by other instructions; this tree's
  kernels/trig.py since it was adopted);
- `trigfree`: this tree's lanes (kernels.flip_core, kernel 2.3.0: (cos, sin, omega) per arm, no
  trig in the step, back on the unit circle after each step).

For two settings (the seed rule: point masses, second pendulum, pi, 25 s; `either` with rods,
g = l = 1, 100 s) it prints, per variant and tolerance (the default; for `trigfree` also times
each of `--factors`):

- accuracy against scipy's DOP853 reference of scripts/check_accuracy.py (cached, chaos-limited
  points excluded): the fraction of well-conditioned points with the same verdict and a flip time
  within 0.01 s (the bar: 99.9 %), and the median and 99th percentile of |t - t_ref| over the
  points where both flip (a finer view than the bar); and the same fraction on `--self-points`
  more starts against the baseline's lanes at 1e-12 (a larger sample, not an independent method);
- speed on a mirror-symmetric sub-grid of the seed grid (as scripts/bench_kernel.py's: cells
  outside the island, one of each mirror pair, every cell integrated to its flip or t_max):
  cells per second of one thread (CPU time, the best of `--repeat` interleaved runs; wall time
  beside it), accepted and rejected steps per cell, and the ratio to the baseline's;
- whether each variant is mirror-symmetric bit for bit on the reference points, and whether its
  flip times there are the baseline's to the bit (`= base`).

    python scripts/bench_trig.py [--baseline 8003618] [--stride 41] [--repeat 3]
        [--factors 0.5,1,2] [--variants baseline,sincos6f,sincos4,trigfree] [--workers 2]
"""

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_kernel  # noqa: E402
import sincos_lanes  # noqa: E402
from check_accuracy import SETTINGS, reference, sample  # noqa: E402

import kernels  # noqa: E402
from kernels.flip_core import flip_times_core  # noqa: E402
from kernels.starts import mirror_unique  # noqa: E402

CASES = {"point-second": 2000, "rod-either": 1000}  # reference points (tests/test_accuracy.py's)
VARIANTS = ("baseline", "sincos6f", "sincos4", "sincos4f", "sincos3", "trigfree")
DEFAULT_VARIANTS = ("baseline", "sincos6f", "sincos4", "trigfree")


def runner(variant: str, cache: Path, baseline: str):
    """run(a, b, physics, flip, tol, counting) -> (flip times, [accepted, rejected] per cell)."""
    core, fields = flip_times_core, len(kernels.STATE_FIELDS)
    if variant != "trigfree":
        source = sincos_lanes.revision_kernels(baseline, cache)
        if variant == "baseline":
            package = sincos_lanes.lanes_at(baseline, cache)
        else:
            spec = variant[len("sincos") :]
            package = sincos_lanes.lanes_with_sincos(
                int(spec[0]), cache, spec.endswith("f"), source
            )
        core, fields = package.flip_core.flip_times_core, len(package.flip_core.STATE_FIELDS)

    def run_lanes(a, b, physics, flip, tol, counting):
        pendulum = flip["pendulum"]
        out = np.empty(a.size)
        states = np.empty((a.size, fields))
        steps = np.zeros((a.size if counting else 0, 2), dtype=np.int64)
        tau = physics.time_scale()
        core(
            a, b, out, states, np.empty((0, fields)), physics.coefficients(),
            float(flip["t_max"]), pendulum in ("first", "either"),
            pendulum in ("second", "either"), float(flip.get("flip_angle", math.pi)), tol, tol,
            1e-2 * tau, 0.25 * tau, steps,
        )  # fmt: skip
        return out, steps.sum(axis=0) / max(a.size, 1)

    return run_lanes


def agreement(got: np.ndarray, t_ref: np.ndarray, good: np.ndarray) -> tuple[float, float, float]:
    """(fraction of the bar, median and 99th percentile |t - t_ref| where both flip)."""
    same = np.isinf(got) == np.isinf(t_ref)
    finite = np.where(np.isinf(got), 0.0, got)
    close = np.isinf(t_ref) | (np.abs(finite - t_ref) < 0.01)
    both = good & np.isfinite(got) & np.isfinite(t_ref)
    dev = np.abs(got[both] - t_ref[both])
    if not good.any():
        return math.nan, math.nan, math.nan
    return (
        float(np.mean((same & close)[good])),
        float(np.median(dev)),
        float(np.quantile(dev, 0.99)),
    )


def grid_cells(setting: str, stride: int) -> tuple[np.ndarray, np.ndarray, int]:
    """The sub-grid's cells to integrate (outside the island, one per mirror pair), all cells."""
    physics, flip = SETTINGS[setting]
    a, b = bench_kernel.seed_subgrid(stride)
    todo = ~kernels.never_flips(a, b, physics, pendulum=flip["pendulum"])
    ua, ub, _ = mirror_unique(a[todo], b[todo])
    return ua, ub, a.size


def self_reference(setting: str, n: int, base) -> tuple:
    """n more starts (seed 2) with the baseline's lanes at rtol = atol = 1e-12 as the reference,
    and the mask of those within 1e-6 s (and of the same verdict) of 1e-13: a larger sample than
    scipy's at no cost, though not independent of the baseline's method."""
    physics, flip = SETTINGS[setting]
    a, b = sample(SETTINGS[setting], n, 2)
    t12, _ = base(a, b, physics, flip, 1e-12, False)
    t13, _ = base(a, b, physics, flip, 1e-13, False)
    same = np.isinf(t12) == np.isinf(t13)
    near = np.isinf(t12) | (np.abs(t12 - np.where(np.isinf(t13), 0.0, t13)) < 1e-6)
    return a, b, t12, same & near


def measure(setting, points, self_points, variants, runs, factors, repeat, stride, cache,
            workers):  # fmt: skip
    """The rows of one setting: accuracy, steps and speed per (variant, factor)."""
    physics, flip = SETTINGS[setting]
    base_tol = kernels.default_tolerance(flip["pendulum"])
    sa, sb, s_ref, s_good = self_reference(setting, self_points, runs["baseline"])
    if points:
        a, b, t_ref, good, _ = reference(setting, points, 1, workers, cache)
    else:  # no scipy reference: accuracy on the self-reference alone, the mirror check there
        a, b, t_ref, good = sa, sb, np.full(sa.size, np.nan), np.zeros(sa.size, bool)
    ga, gb, cells = grid_cells(setting, stride)
    scipy = (
        f"{a.size} scipy reference points ({good.sum()} well-conditioned)"
        if points
        else "no scipy reference"
    )
    print(f"\n{setting}: {scipy}; sub-grid "
          f"{cells} cells, {ga.size} integrated; default tolerance {base_tol:g}",
          flush=True)  # fmt: skip
    print(f"self-reference: {sa.size} other points, the baseline's lanes at 1e-12, "
          f"{s_good.sum()} within 1e-6 s of 1e-13 (the rest excluded)", flush=True)  # fmt: skip
    rows = {}
    for v in variants:
        runs[v](ga[:16], gb[:16], physics, flip, base_tol, False)  # compile outside the timing
        for f in factors if v == "trigfree" else [1.0]:
            tol = base_tol * f
            got, _ = runs[v](a, b, physics, flip, tol, False)
            mirrored, _ = runs[v](-a, -b, physics, flip, tol, False)
            _, steps = runs[v](ga, gb, physics, flip, tol, True)
            own, _ = runs[v](sa, sb, physics, flip, tol, False)
            rows[v, f] = dict(tol=tol, acc=agreement(got, t_ref, good), steps=steps,
                              own=agreement(own, s_ref, s_good), got=got,
                              mirror=bool(np.array_equal(got, mirrored)), cpu=math.inf,
                              wall=math.inf)  # fmt: skip
    for _ in range(repeat):  # interleaved, so a neighbour's burst hits every variant alike
        for (v, f), row in rows.items():
            w0, c0 = time.perf_counter(), time.process_time()
            runs[v](ga, gb, physics, flip, base_tol * f, False)
            cpu, wall = time.process_time() - c0, time.perf_counter() - w0
            row["cpu"] = min(row["cpu"], cpu)
            row["wall"] = min(row["wall"], wall)
    base = rows.get(("baseline", 1.0))
    print(f"{'variant':15s} {'tol':>7s} {'agree %':>8s} {'median dt':>10s} {'p99 dt':>9s} "
          f"{'self %':>7s} {'self med':>8s} "
          f"{'mirror':>6s} {'acc':>6s} {'rej':>5s} {'cells/s':>8s} {'ratio':>6s} "
          f"{'wall ratio':>10s} {'= base':>7s}")  # fmt: skip
    for (v, _), r in rows.items():
        rate, med, p99 = r["acc"]
        ratio = base["cpu"] / r["cpu"] if base else math.nan
        wall = base["wall"] / r["wall"] if base else math.nan
        same = "bits" if base and np.array_equal(r["got"], base["got"]) else "no"
        print(f"{v:15s} {r['tol']:7.1e} {100 * rate:8.3f} {med:10.1e} {p99:9.1e} "
              f"{100 * r['own'][0]:7.2f} {r['own'][1]:8.1e} "
              f"{'exact' if r['mirror'] else 'NO':>6s} {r['steps'][0]:6.0f} {r['steps'][1]:5.0f} "
              f"{ga.size / r['cpu']:8.0f} {ratio:5.2f}x {wall:9.2f}x {same:>7s}",
              flush=True)  # fmt: skip
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--setting", default="all", choices=["all", *CASES])
    parser.add_argument(
        "--variants", default=",".join(DEFAULT_VARIANTS), help="baseline first: the ratios' base"
    )
    parser.add_argument("--baseline", default=sincos_lanes.BASELINE, help="git revision")
    parser.add_argument(
        "--factors", default="0.5,1,2", help="trigfree's tolerances, times the default"
    )
    parser.add_argument("--stride", type=int, default=41, help="seed sub-grid stride (41)")
    parser.add_argument("--repeat", type=int, default=3, help="timed runs per row (best)")
    parser.add_argument(
        "--points", default=",".join(f"{k}={v}" for k, v in CASES.items()),
        help="scipy reference points per setting (a new count computes one: minutes; 0: none)",
    )  # fmt: skip
    parser.add_argument("--self-points", type=int, default=2000, help="self-reference points")
    parser.add_argument("--workers", type=int, default=2, help="processes for a new reference")
    parser.add_argument("--cache", type=Path, default=Path.home() / ".cache" / "dpfractal")
    args = parser.parse_args()
    variants = args.variants.split(",")
    bad = sorted(set(variants) - set(VARIANTS))
    if bad:
        parser.error(f"--variants: unknown {', '.join(bad)} (known: {', '.join(VARIANTS)})")
    if variants[0] != "baseline":
        parser.error("--variants: must start with baseline")
    factors = [float(f) for f in args.factors.split(",")]
    if 1.0 not in factors:
        parser.error("--factors: must include 1 (the defaults, the ratios' baseline)")
    runs = {v: runner(v, args.cache, args.baseline) for v in variants}
    print("one thread; cells/s from CPU time, best of "
          f"{args.repeat}; ratios against the baseline's lanes, same run")  # fmt: skip
    points = dict(CASES) | {k: int(v) for k, v in (p.split("=") for p in args.points.split(","))}
    for setting in CASES if args.setting == "all" else [args.setting]:
        measure(setting, points[setting], args.self_points, variants, runs, factors, args.repeat,
                args.stride, args.cache, args.workers)  # fmt: skip


if __name__ == "__main__":
    main()
