"""Kernel throughput on the seed grid, against baselines on the same points in the same run.

The points are a mirror-symmetric sub-grid of the seed map (point masses, second pendulum,
t_max = 25 s, 3162 x 3162 cell centres over [-pi, pi]^2, every `stride`-th cell), island
included, so the mix of cheap and expensive points is the full map's. Times are CPU seconds of
this single-threaded process (points/s per core), which other load on a shared machine disturbs
less than wall time; still, compare the ratios, not the absolute figures.

    python scripts/bench_kernel.py [--stride 17] [--scipy 100]
"""

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from naive import loop_flip_times, rk4_flip_times, scipy_flip  # noqa: E402

import kernels  # noqa: E402
from kernels.flip_core import flip_times_core  # noqa: E402

PHYSICS = kernels.Pendulum(model="point", g=9.81, length=1.0, mass=1.0)
SEED = dict(t_max=25.0, pendulum="second")
N = 3162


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--stride", type=int, default=17, help="sub-grid stride (default 17)")
    parser.add_argument("--scipy", type=int, default=100, help="points for scipy (default 100)")
    parser.add_argument("--loop-points", type=int, default=4000, help="points per plain loop")
    args = parser.parse_args()
    a, b = seed_subgrid(args.stride)
    coeffs = PHYSICS.coefficients()
    angle, t_max = math.pi, SEED["t_max"]
    rtol = kernels.default_tolerance("second")

    # Compile everything first; compilation is not throughput.
    kernels.flip_times(a[:4], b[:4], PHYSICS, **SEED)
    loop_flip_times(a[:2], b[:2], coeffs, t_max, False, True, angle, rtol, rtol)
    rk4_flip_times(a[:2], b[:2], coeffs, t_max, False, True, angle, 0.002)

    got, t_kernel = timed(kernels.flip_times, a, b, PHYSICS, **SEED)
    rate = {"kernel (lanes, SIMD, island + mirror skipped)": a.size / t_kernel}
    # The same lanes without the wrapper's shortcuts: every point integrated.
    every = np.empty(a.size)
    states = np.empty((a.size, len(kernels.STATE_FIELDS)))
    no_start = np.empty((0, len(kernels.STATE_FIELDS)))
    tau = PHYSICS.time_scale()
    _, t_core = timed(
        flip_times_core, a, b, every, states, no_start, coeffs, t_max, False, True, angle, rtol,
        rtol, 1e-2 * tau, 0.25 * tau,
    )  # fmt: skip
    rate["kernel lanes only (every point integrated)"] = a.size / t_core

    # The per-point loops take a random sample of the same points (they have no shortcuts, so
    # a sample's rate is the whole grid's rate).
    rng = np.random.default_rng(0)
    pick = rng.choice(a.size, size=min(args.loop_points, a.size), replace=False)
    loop, t_loop = timed(
        loop_flip_times, a[pick], b[pick], coeffs, t_max, False, True, angle, rtol, rtol
    )
    rate["plain per-point numba loop, same DP5(4) and tolerance"] = pick.size / t_loop
    _, t_rk4 = timed(rk4_flip_times, a[pick], b[pick], coeffs, t_max, False, True, angle, 0.002)
    rate["plain per-point numba loop, RK4 dt = 0.002 s"] = pick.size / t_rk4
    few = pick[: args.scipy]
    t0 = time.process_time()
    for i in few:
        scipy_flip(a[i], b[i], coeffs, t_max, (1,), angle, rtol, rtol, max_step=np.inf)
    rate[f"scipy DOP853, rtol {rtol:g} (sample)"] = few.size / (time.process_time() - t0)

    both = np.isinf(loop) == np.isinf(got[pick])
    close = np.isinf(loop) | (np.abs(loop - np.where(np.isinf(got[pick]), 0, got[pick])) < 0.01)
    agree = np.mean(both & close)
    base = rate["plain per-point numba loop, same DP5(4) and tolerance"]
    print(f"seed sub-grid: {a.size} points (stride {args.stride} of {N}^2), single thread")
    print(f"{'method':58s} {'points/s':>10s} {'vs plain loop':>14s}")
    for name, r in rate.items():
        print(f"{name:58s} {r:10.0f} {r / base:13.1f}x")
    print(f"kernel vs plain loop: same verdict and flip time within 0.01 s on {100 * agree:.2f} %")


if __name__ == "__main__":
    main()
