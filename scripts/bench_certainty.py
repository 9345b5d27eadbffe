"""The cost of the certainty layer: flip_time alone against flip_time + certainty, one run.

On a mirror-symmetric sub-grid of the seed map (every `stride`-th cell of 3162^2 over
[-pi, pi]^2, island included, like scripts/bench_kernel.py), single thread, CPU seconds: the
flip-time metric alone, then the flip-time and certainty metrics as a tile task computes them,
then each of the layer's two extra integrations alone (the moved start; the looser tolerance).

    python scripts/bench_certainty.py [--stride 17] [--repeat 2]
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))

from bench_kernel import seed_subgrid  # noqa: E402

import kernels  # noqa: E402
from pipeline.config import load_job  # noqa: E402
from pipeline.metrics import compute_metric, compute_order, job_metrics, shifted_starts  # noqa: E402
from pipeline.metrics.certainty import energy_error  # noqa: E402


def _metrics(job, a, b) -> dict:
    values: dict = {}
    for metric in compute_order(job_metrics(job)):
        values |= compute_metric(metric, job, a, b, values)
    return values


def best_of(repeat: int, fn, *args) -> tuple[object, float]:
    """The result and the least CPU time (s) of `repeat` calls."""
    times = []
    for _ in range(repeat):
        start = time.process_time()
        out = fn(*args)
        times.append(time.process_time() - start)
    return out, min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--stride", type=int, default=17)
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args()
    plain = load_job(ROOT / "configs" / "seed-10M.yaml")
    layered = load_job(ROOT / "configs" / "seed-10M-certainty.yaml")
    a, b = seed_subgrid(args.stride)
    _metrics(layered, a[:200], b[:200])  # compile outside the timings
    kwargs = layered.kernel_kwargs()
    settings = layered.certainty
    loose = kwargs | {k: kwargs[k] * settings.loose_factor for k in ("rtol", "atol")}
    moved = shifted_starts(a, b, settings.epsilon)
    _, t_plain = best_of(args.repeat, _metrics, plain, a, b)
    values, t_layer = best_of(args.repeat, _metrics, layered, a, b)
    _, t_moved = best_of(args.repeat, lambda: kernels.flip_times(*moved, **kwargs))
    _, t_loose = best_of(args.repeat, lambda: kernels.flip_times(a, b, **loose))
    n = a.size
    flags = values["certainty"]
    print(f"{n} cells of the seed grid (every {args.stride}th), single thread, CPU s, "
          f"best of {args.repeat}")  # fmt: skip
    rows = [
        ("flip_time only", t_plain),
        ("flip_time + certainty", t_layer),
        ("  of it: the moved start (tolerance as the map)", t_moved),
        (f"  of it: the start at {settings.loose_factor:g}x looser tolerance", t_loose),
    ]
    for label, seconds in rows:
        print(f"{label:52s} {seconds:7.2f} s  {n / seconds:9,.0f} points/s  "
              f"{seconds / t_plain:5.2f}x")  # fmt: skip
    _, states = kernels.flip_times(a, b, **kwargs, with_states=True)
    error = energy_error(a, b, states, layered.physics.pendulum())
    error = error[np.isfinite(error)]
    quantiles = ", ".join(f"{q:g}: {np.quantile(error, q):.2g}" for q in (0.5, 0.99, 0.9999))
    print(
        f"energy error |dH|/Q at the last step of {error.size} integrated cells: "
        f"max {error.max():.2g}; quantiles {quantiles} (bound {settings.energy_bound:g})"
    )
    print(f"flagged: start-sensitive {np.mean((flags & 1) != 0):.2%}, integration-limited "
          f"{np.mean((flags & 2) != 0):.2%}, energy {np.mean((flags & 4) != 0):.2%}, "
          f"any {np.mean(flags != 0):.2%}")  # fmt: skip


if __name__ == "__main__":
    main()
