"""Cost of the chaos indicators per cell against the flip-time kernel, in the same run.

Points: a mirror-symmetric sub-grid of the seed map (point masses, 25 s, 3162^2 cell centres
over [-pi, pi]^2, every `stride`-th cell), as scripts/bench_kernel.py. Rows, CPU seconds of
this single thread:
- the flip-time kernel as a job runs it (`flip_times`: island skipped, mirror pairs once, each
  lane retired at its first flip);
- the same lane loop run over the whole horizon for every point (a flip angle never reached):
  the cost of the plain state per step, at the flip kernel's tolerance and at the chaos one;
- `chaos_indicators` as a job runs it (mirror pairs once, island included, every cell to t_max);
- its lane core over every point: state + tangent + MEGNO per step.

    python scripts/bench_chaos.py [--stride 23]
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_kernel import PHYSICS, seed_subgrid  # noqa: E402

import kernels  # noqa: E402
from kernels.chaos_core import chaos_core  # noqa: E402
from kernels.flip_core import flip_times_core  # noqa: E402

T_MAX = 25.0


def timed(fn, *args, **kw) -> float:
    t0 = time.process_time()
    fn(*args, **kw)
    return time.process_time() - t0


def whole_horizon_flip_core(a: np.ndarray, b: np.ndarray, tol: float) -> None:
    tau = PHYSICS.time_scale()
    out = np.empty(a.shape[0])
    states = np.empty((a.shape[0], len(kernels.STATE_FIELDS)))
    no_start = np.empty((0, len(kernels.STATE_FIELDS)))
    no_count = np.empty((0, 2), dtype=np.int64)
    flip_times_core(
        a, b, out, states, no_start, PHYSICS.coefficients(), T_MAX, False, True, 1e9, tol, tol,
        1e-2 * tau, 0.25 * tau, no_count,
    )  # fmt: skip


def all_points_chaos_core(a: np.ndarray, b: np.ndarray) -> None:
    tau = PHYSICS.time_scale()
    n = a.shape[0]
    outs = [np.empty(n) for _ in range(3)]
    tol, renorm = kernels.CHAOS_TOLERANCE, kernels.default_renormalisation(PHYSICS)
    chaos_core(
        a, b, *outs, PHYSICS.coefficients(), T_MAX, False, True, False, tol, tol, 1e-2 * tau,
        0.25 * tau, tau, renorm,
    )  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stride", type=int, default=23)
    args = parser.parse_args()
    a, b = seed_subgrid(args.stride)
    n = a.shape[0]
    flip_tol = kernels.default_tolerance("second")
    # Compile (or load from the cache) before timing.
    kernels.flip_times(a[:64], b[:64], PHYSICS, t_max=T_MAX)
    kernels.chaos_indicators(a[:64], b[:64], PHYSICS, t_max=T_MAX)
    whole_horizon_flip_core(a[:64], b[:64], flip_tol)
    all_points_chaos_core(a[:64], b[:64])
    rows = [
        ("flip_times (job: island + mirror skipped, stops at the flip)",
         timed(kernels.flip_times, a, b, PHYSICS, t_max=T_MAX)),
        (f"flip lanes, every point to t_max, tol {flip_tol:g}",
         timed(whole_horizon_flip_core, a, b, flip_tol)),
        (f"flip lanes, every point to t_max, tol {kernels.CHAOS_TOLERANCE:g}",
         timed(whole_horizon_flip_core, a, b, kernels.CHAOS_TOLERANCE)),
        ("chaos_indicators (job: mirror pairs once, island included)",
         timed(kernels.chaos_indicators, a, b, PHYSICS, t_max=T_MAX)),
        (f"chaos lanes, every point to t_max, tol {kernels.CHAOS_TOLERANCE:g}",
         timed(all_points_chaos_core, a, b)),
    ]  # fmt: skip
    base = rows[0][1]
    same_tol = rows[2][1]
    print(f"{n} cells of the seed grid (stride {args.stride}), 25 s, CPU s of one thread")
    print("| method | points/s per core | µs per cell | vs flip_times | vs flip lanes, same tol |")
    print("|---|---|---|---|---|")
    for name, seconds in rows:
        print(
            f"| {name} | {n / seconds:,.0f} | {1e6 * seconds / n:,.1f} | {seconds / base:.2f}× | "
            f"{seconds / same_tol:.2f}× |"
        )


if __name__ == "__main__":
    main()
