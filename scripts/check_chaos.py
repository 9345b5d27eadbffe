"""Measure the chaos indicators against scipy's DOP853 on the variational system.

For random starts over (-pi, pi)^2 (island included: its orbits are the regular ones), the
reference (tests/chaos_reference.py: complex-step tangent, renormalised every 1 s) runs at
rtol = atol = 1e-12 and again at 1e-13 / 1e-14 (kept under ~/.cache/dpfractal per setting,
points and seed). Starts where the two agree on lambda, <Y> and
the final state (1e-3, 1e-3, 1e-6) are well-conditioned: there the kernel's lambda and <Y> must
be within a few percent. On every start the regular/chaotic verdict (<Y> below or above
REGULAR_MEGNO) must agree on at least 99 %; on the chaos-limited chaotic starts, only the sea's
mean exponent can be compared.

    python scripts/check_chaos.py --points 300 --setting seed [--tolerances 1e-9 1e-10 1e-11]

`--threshold-study` instead asks where the regular/chaotic threshold belongs: <Y> of random
starts at t_max and at a long horizon (default 200 s), where chaotic orbits have grown well
apart; it prints the long-horizon histogram and how each candidate threshold at t_max
classifies the starts that are regular (<Y> < 2.5) at the long horizon.

    python scripts/check_chaos.py --threshold-study --points 6000 [--horizon 200]
"""

import argparse
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from chaos_reference import reference_set  # noqa: E402

import kernels  # noqa: E402
from pipeline.metrics import REGULAR_MEGNO  # noqa: E402

CACHE = Path.home() / ".cache" / "dpfractal"
SETTINGS = {
    "seed": (kernels.Pendulum(), 25.0),
    "rods": (kernels.Pendulum(model="rod", g=1.0, length=1.0, length2=0.7, mass2=1.8), 40.0),
}


def _reference(args: tuple) -> dict:
    starts, physics, t_max = args
    return reference_set(starts, physics.coefficients(), physics.time_scale(), t_max)


def reference(starts: np.ndarray, physics, t_max: float, jobs: int, name: str) -> dict:
    """The DOP853 reference of these starts, computed once and kept under ~/.cache/dpfractal
    (it does not depend on the kernel: a kernel change is checked against the same figures)."""
    path = CACHE / f"chaos-reference-{name}.npz"
    if path.exists():
        return dict(np.load(path))
    chunks = np.array_split(starts, jobs * 4)
    with ProcessPoolExecutor(jobs) as pool:
        parts = list(pool.map(_reference, [(c, physics, t_max) for c in chunks]))
    ref = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, **ref)
    return ref


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=300)
    parser.add_argument("--setting", choices=sorted(SETTINGS), default="seed")
    parser.add_argument("--tolerances", type=float, nargs="+", default=[1e-9, 1e-10, 1e-11])
    parser.add_argument("--seed", type=int, default=140)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--threshold-study", action="store_true")
    parser.add_argument("--horizon", type=float, default=200.0)
    args = parser.parse_args()
    physics, t_max = SETTINGS[args.setting]
    starts = np.random.default_rng(args.seed).uniform(-math.pi, math.pi, (args.points, 2))
    if args.threshold_study:
        threshold_study(starts, physics, t_max, args.horizon)
        return
    t0 = time.perf_counter()
    ref = reference(starts, physics, t_max, args.jobs, f"{args.setting}-{args.points}-{args.seed}")
    good = ref["converged"]
    print(
        f"{args.setting}: {args.points} starts, t_max {t_max:g} s; reference "
        f"{time.perf_counter() - t0:.0f} s; well-conditioned {good.sum()} ({good.mean():.1%})"
    )
    chaotic = ~good & (ref["megno"] > REGULAR_MEGNO)
    print(
        f"reference: regular (<Y> < {REGULAR_MEGNO:g}) {np.mean(ref['megno'] < REGULAR_MEGNO):.1%}"
    )
    print("| tolerance | λ max rel. error | <Y> max rel. error | same verdict | sea mean λ |")
    print("|---|---|---|---|---|")
    for tol in args.tolerances:
        lyap, megno, _ = kernels.chaos_indicators(
            starts[:, 0], starts[:, 1], physics, t_max=t_max, rtol=tol, atol=tol
        )
        lyap_err = np.abs(lyap - ref["lyapunov"]) / np.maximum(np.abs(ref["lyapunov"]), 0.1)
        megno_err = np.abs(megno - ref["megno"]) / np.maximum(np.abs(ref["megno"]), 1.0)
        verdict = np.mean((megno < REGULAR_MEGNO) == (ref["megno"] < REGULAR_MEGNO))
        sea = lyap[chaotic].mean() / ref["lyapunov"][chaotic].mean() if chaotic.any() else math.nan
        print(
            f"| {tol:g} | {lyap_err[good].max():.2e} | {megno_err[good].max():.2e} | "
            f"{verdict:.2%} | {lyap[chaotic].mean():.3f} vs {ref['lyapunov'][chaotic].mean():.3f}"
            f" 1/s ({sea - 1:+.1%}, {chaotic.sum()} starts) |"
        )


def threshold_study(starts: np.ndarray, physics, t_max: float, horizon: float) -> None:
    """Print <Y>'s long-horizon histogram and the verdicts of thresholds at t_max."""
    _, short, _ = kernels.chaos_indicators(starts[:, 0], starts[:, 1], physics, t_max=t_max)
    _, long, _ = kernels.chaos_indicators(starts[:, 0], starts[:, 1], physics, t_max=horizon)
    edges = [-1, 1, 2, 2.5, 3, 4, 6, 10, 20, 50, 1e9]
    counts, _ = np.histogram(long, edges)
    print(f"<Y>({horizon:g} s) of {len(starts)} random starts:")
    bins = zip(edges[:-1], edges[1:], counts, strict=True)
    print("  " + "  ".join(f"[{lo:g}, {hi:g}): {c}" for lo, hi, c in bins))
    regular = long < REGULAR_MEGNO
    print(f"regular at {horizon:g} s (<Y> < {REGULAR_MEGNO:g}): {regular.mean():.1%}")
    print(f"| threshold on <Y>({t_max:g} s) | same verdict | regular called chaotic | "
          "chaotic called regular |")  # fmt: skip
    print("|---|---|---|---|")
    for cut in (2.0, 2.5, 3.0, 4.0, 6.0):
        call = short < cut
        print(f"| {cut:g} | {np.mean(call == regular):.2%} | {np.mean(regular & ~call):.2%} | "
              f"{np.mean(~regular & call):.2%} |")  # fmt: skip


if __name__ == "__main__":
    main()
