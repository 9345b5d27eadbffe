"""Check the certainty layer's start-sensitive flag against an independent reference.

On random cells of the seed's 10M grid (configs/seed-10M.yaml), the reference is scipy's DOP853
at rtol = atol = 1e-12 and at rtol 1e-13 / atol 1e-14 from the start, and at 1e-12 from the
start moved by epsilon along (1, 1)/sqrt 2 (the layer's own shift, `shifted_starts`). A cell is
start-sensitive in the reference when the moved start's verdict or flip time (beyond 0.01 s)
differs from the start's. Prints the confusion matrix of the layer's flag against the
reference's by flip-time band, the flag's recall and precision (goals: >= 90 % each), and how
many unflagged cells agree with the reference flip time (goal: >= 99.99 %).

    python scripts/check_certainty.py --cells 20000 [--workers 2] [--cache DIR]

The reference takes about an hour and a half on 2 shared cores (it resumes from its partial
cache if stopped); it is cached under --cache (default ~/.cache/dpfractal) and read from there
afterwards. The one for 20,000 cells, seed 1, is committed: --cache scripts/reference.
"""

import argparse
import math
import os
import sys
import time
from multiprocessing import Pool
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from naive import scipy_flip  # noqa: E402

import kernels  # noqa: E402
from pipeline.config import load_job  # noqa: E402
from pipeline.metrics.certainty import FLAG_START, shifted_starts  # noqa: E402
from pipeline.metrics.selection import job_metrics  # noqa: E402
from pipeline.tiling import axis_centres  # noqa: E402

JOB = load_job(ROOT / "configs" / "seed-10M.yaml").model_copy(
    update={"metrics": ("flip_time", "certainty")}
)
BANDS = [(0.0, 5.0), (5.0, 10.0), (10.0, 15.0), (15.0, 20.0), (20.0, 25.0), (math.inf, math.inf)]
TIME_TOLERANCE = 0.01


def sample_cells(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """n distinct random cells of the seed grid (their centres, rad)."""
    centres = axis_centres(JOB.grid)
    n_rows, n_cols = JOB.grid.shape
    rng = np.random.default_rng(seed)
    flat = rng.choice(n_rows * n_cols, size=n, replace=False)
    rows, cols = np.divmod(flat, n_cols)
    return centres["theta1"][cols], centres["theta2"][rows]


def _one(args: tuple[float, float, float, float]) -> tuple[float, float, float, bool]:
    th1, th2, mv1, mv2 = args
    physics = JOB.physics.pendulum()
    coeffs, t_max = physics.coefficients(), JOB.flip.t_max
    island = kernels.never_flips(np.array([th1, mv1]), np.array([th2, mv2]), physics)
    t12 = t13 = t_moved = math.inf
    same = True
    if not island[0]:
        t12, y12 = scipy_flip(th1, th2, coeffs, t_max, (1,), math.pi, 1e-12, 1e-12)
        t13, y13 = scipy_flip(th1, th2, coeffs, t_max, (1,), math.pi, 1e-13, 1e-14)
        same = math.isinf(t12) == math.isinf(t13) and np.max(np.abs(np.subtract(y12, y13))) < 1e-6
        if same and not math.isinf(t12):
            same = abs(t12 - t13) < 1e-6
    if not island[1]:
        t_moved = scipy_flip(mv1, mv2, coeffs, t_max, (1,), math.pi, 1e-12, 1e-12)[0]
    return t12, t13, t_moved, bool(same)


def _table(a: np.ndarray, b: np.ndarray, rows: list) -> dict:
    table = np.array(rows)
    return dict(a=a[: len(rows)], b=b[: len(rows)], t12=table[:, 0], t13=table[:, 1],
                t_moved=table[:, 2], conditioned=table[:, 3].astype(bool))  # fmt: skip


def reference(
    n: int, seed: int, epsilon: float, workers: int, cache: Path, partial_only: bool = False
) -> dict:
    """The reference for n cells (cached; a partial cache is resumed chunk by chunk).

    With `partial_only`, the cells done so far (a random sample too) and nothing computed.
    """
    path = cache / f"certainty-seed10M-{n}-{seed}-{epsilon:g}.npz"
    if path.exists():
        return dict(np.load(path))
    a, b = sample_cells(n, seed)
    ma, mb = shifted_starts(a, b, epsilon)
    partial = path.with_suffix(".partial.npz")
    rows = list(np.load(partial)["rows"]) if partial.exists() else []
    if partial_only:
        if not rows:
            raise SystemExit(f"no partial reference at {partial}")
        return _table(a, b, rows)
    jobs = list(zip(a, b, ma, mb, strict=True))[len(rows) :]
    start = time.perf_counter()
    chunk = 200
    with Pool(workers, initializer=os.nice, initargs=(10,)) as pool:
        for k in range(0, len(jobs), chunk):
            rows += pool.map(_one, jobs[k : k + chunk], chunksize=4)
            cache.mkdir(parents=True, exist_ok=True)
            np.savez(partial, rows=np.array(rows))
            done = k + len(jobs[k : k + chunk])
            print(f"reference: {len(rows)}/{n} cells, {time.perf_counter() - start:.0f} s "
                  f"({done / (time.perf_counter() - start):.1f} cells/s)", flush=True)  # fmt: skip
    result = _table(a, b, rows)
    np.savez_compressed(path, **result)
    partial.unlink(missing_ok=True)
    return result


def _changed(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        far = np.abs(x - y) > TIME_TOLERANCE
    return (np.isinf(x) != np.isinf(y)) | (np.isfinite(x) & np.isfinite(y) & far)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cells", type=int, default=20000)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--epsilon", type=float, default=JOB.certainty.epsilon)
    parser.add_argument("--cache", type=Path, default=Path.home() / ".cache" / "dpfractal")
    parser.add_argument(
        "--partial", action="store_true",
        help="compare on the cells of an unfinished reference (computes nothing)",
    )  # fmt: skip
    args = parser.parse_args()
    ref = reference(args.cells, args.seed, args.epsilon, args.workers, args.cache, args.partial)
    a, b = ref["a"], ref["b"]
    job = JOB.model_copy(update={"certainty": JOB.certainty.model_copy(
        update={"epsilon": args.epsilon})})  # fmt: skip
    start = time.perf_counter()
    values: dict = {}
    for metric in sorted(job_metrics(job), key=lambda m: bool(m.uses)):
        given = {name: values[name] for name in metric.uses}
        values |= metric.compute(job, a, b, given) if metric.uses else metric.compute(job, a, b)
    layer_s = time.perf_counter() - start
    flags, t_kernel = values["certainty"], values["flip_time"]
    flagged = (flags & FLAG_START) != 0
    truth = _changed(ref["t12"], ref["t_moved"])
    print(f"{a.size} random cells of the seed 10M grid, epsilon {args.epsilon:g} rad "
          f"(layer: {layer_s:.1f} s here)")  # fmt: skip
    print(f"{'reference flip time':>22s} {'cells':>6s} {'both':>6s} {'layer only':>10s} "
          f"{'ref only':>8s} {'neither':>8s}")  # fmt: skip
    t12 = ref["t12"]
    for low, high in BANDS:
        band = np.isinf(t12) if math.isinf(low) else (t12 >= low) & (t12 < high)
        label = "no flip (or island)" if math.isinf(low) else f"{low:g}-{high:g} s"
        counts = [
            int((band & f & t).sum())
            for f, t in ((flagged, truth), (flagged, ~truth), (~flagged, truth), (~flagged, ~truth))
        ]
        print(f"{label:>22s} {int(band.sum()):6d} {counts[0]:6d} {counts[1]:10d} "
              f"{counts[2]:8d} {counts[3]:8d}")  # fmt: skip
    tp, fp, fn = (flagged & truth).sum(), (flagged & ~truth).sum(), (~flagged & truth).sum()
    print(f"start-sensitive: reference {int(truth.sum())} ({100 * truth.mean():.2f} %), layer "
          f"{int(flagged.sum())}; recall {100 * tp / max(tp + fn, 1):.2f} %, precision "
          f"{100 * tp / max(tp + fp, 1):.2f} % (goals >= 90 %)")  # fmt: skip
    clean = flags == 0
    agree = ~_changed(t_kernel, t12)
    conditioned = ref["conditioned"]
    print(f"unflagged cells: {int(clean.sum())}; agree with the reference flip time "
          f"{int((clean & agree).sum())} ({100 * (clean & agree).sum() / clean.sum():.3f} %, "
          f"goal >= 99.99 %); of them well-conditioned (1e-12 vs 1e-13) "
          f"{int((clean & conditioned).sum())}")  # fmt: skip
    print(f"flag counts: start {int(flagged.sum())}, integration "
          f"{int(((flags & 2) != 0).sum())}, energy {int(((flags & 4) != 0).sum())}; "
          f"ill-conditioned cells {int((~conditioned).sum())}, of them flagged "
          f"{int((~conditioned & (flags != 0)).sum())}")  # fmt: skip
    for i in np.flatnonzero(clean & ~agree)[:5]:
        print(f"    unflagged, disagrees at ({a[i]:.6f}, {b[i]:.6f}): reference {t12[i]}, "
              f"kernel {t_kernel[i]}")  # fmt: skip


if __name__ == "__main__":
    main()
