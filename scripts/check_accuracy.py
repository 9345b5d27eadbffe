"""Measure the kernel against scipy's DOP853 reference (PHYSICS.md, "How accurate is accurate").

For random starts outside the energy island, the reference runs at rtol = atol = 1e-12 and again
at rtol 1e-13 / atol 1e-14; points where the two disagree (verdict, flip time within 1e-6, state
within 1e-6) are chaos-limited and excluded. On the rest, the kernel must give the same verdict
and a flip time within 0.01 for at least 99.9 % of points.

    python scripts/check_accuracy.py --points 1000 --setting all [--rtol 1e-9]
"""

import argparse
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from naive import scipy_flip  # noqa: E402

import kernels  # noqa: E402

POINT = kernels.Pendulum(model="point", g=9.81, length=1.0)
ROD = kernels.Pendulum(model="rod", g=1.0, length=1.0)
SETTINGS = {
    # name: (physics, flip rule)
    "point-second": (POINT, dict(t_max=25.0, pendulum="second")),
    "rod-either": (ROD, dict(t_max=100.0, pendulum="either")),
    "point-first": (POINT, dict(t_max=25.0, pendulum="first")),
    "point-second-2pi": (POINT, dict(t_max=25.0, pendulum="second", flip_angle=2 * math.pi)),
}
WATCH = {"second": (1,), "first": (0,), "either": (0, 1)}


def sample(setting: tuple, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """n uniform random starts in (-pi, pi)^2 outside the energy island."""
    physics, flip = setting
    rng = np.random.default_rng(seed)
    a, b = np.empty(0), np.empty(0)
    while a.size < n:
        x, y = rng.uniform(-math.pi, math.pi, (2, 4 * n))
        keep = ~kernels.never_flips(x, y, physics, pendulum=flip["pendulum"])
        a, b = np.concatenate([a, x[keep]]), np.concatenate([b, y[keep]])
    return a[:n], b[:n]


def _reference(args):
    th1, th2, (physics, flip) = args
    coeffs = physics.coefficients()
    angle = flip.get("flip_angle", math.pi)
    watch = WATCH[flip["pendulum"]]
    t12, y12 = scipy_flip(th1, th2, coeffs, flip["t_max"], watch, angle, 1e-12, 1e-12)
    t13, y13 = scipy_flip(th1, th2, coeffs, flip["t_max"], watch, angle, 1e-13, 1e-14)
    same = (math.isinf(t12) == math.isinf(t13)) and np.max(np.abs(np.subtract(y12, y13))) < 1e-6
    if same and not math.isinf(t12):
        same = abs(t12 - t13) < 1e-6
    return t12, same


def reference(name: str, n: int, seed: int, workers: int, cache: Path | None) -> tuple:
    """Starts, reference flip times and the well-conditioned mask (cached: it takes minutes)."""
    path = cache / f"accuracy-{name}-{n}-{seed}.npz" if cache else None
    if path and path.exists():
        z = np.load(path)
        return z["a"], z["b"], z["t_ref"], z["conditioned"], 0.0
    setting = SETTINGS[name]
    a, b = sample(setting, n, seed)
    t0 = time.perf_counter()
    jobs = [(x, y, setting) for x, y in zip(a, b, strict=True)]
    with ProcessPoolExecutor(workers) as pool:
        ref = list(pool.map(_reference, jobs, chunksize=8))
    t_ref = np.array([r[0] for r in ref])
    conditioned = np.array([r[1] for r in ref])
    if path:
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, a=a, b=b, t_ref=t_ref, conditioned=conditioned)
    return a, b, t_ref, conditioned, time.perf_counter() - t0


def check(name: str, n: int, seed: int, workers: int, cache: Path | None, **kernel_kw) -> dict:
    """Compare the kernel with the reference on n points; return the counts."""
    physics, flip = SETTINGS[name]
    a, b, t_ref, conditioned, ref_s = reference(name, n, seed, workers, cache)
    t0 = time.perf_counter()
    got = kernels.flip_times(a, b, physics, **flip, **kernel_kw)
    kernel_s = time.perf_counter() - t0
    same_verdict = np.isinf(got) == np.isinf(t_ref)
    close = np.where(np.isinf(t_ref), True, np.abs(np.where(np.isinf(got), 0, got) - t_ref) < 0.01)
    good = same_verdict & close
    m = conditioned.sum()
    bad = np.flatnonzero(conditioned & ~good)
    return dict(
        setting=name, points=n, conditioned=int(m), agree=int((good & conditioned).sum()),
        rate=float((good & conditioned).sum() / m), reference_s=ref_s, kernel_s=kernel_s,
        worst=[(float(a[i]), float(b[i]), float(t_ref[i]), float(got[i])) for i in bad[:5]],
    )  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--points", type=int, default=1000)
    parser.add_argument("--setting", default="all", choices=["all", *SETTINGS])
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--rtol", type=float, default=None, help="kernel rtol (default: its own)")
    parser.add_argument("--atol", type=float, default=None, help="kernel atol (default: its own)")
    parser.add_argument(
        "--cache", type=Path, default=Path.home() / ".cache" / "dpfractal",
        help="folder for reference results (default ~/.cache/dpfractal)",
    )  # fmt: skip
    args = parser.parse_args()
    kw = {k: v for k, v in (("rtol", args.rtol), ("atol", args.atol)) if v is not None}
    names = list(SETTINGS) if args.setting == "all" else [args.setting]
    for name in names:
        r = check(name, args.points, args.seed, args.workers, args.cache, **kw)
        print(
            f"{r['setting']:18s} points {r['points']}  well-conditioned {r['conditioned']}  "
            f"agree {r['agree']}  rate {100 * r['rate']:.3f} %  "
            f"(kernel {r['kernel_s']:.2f} s, reference {r['reference_s']:.0f} s)"
        )
        for w in r["worst"]:
            print(f"    disagrees at ({w[0]:.6f}, {w[1]:.6f}): reference {w[2]}, kernel {w[3]}")


if __name__ == "__main__":
    main()
