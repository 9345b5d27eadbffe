"""`dpfractal dimension`: how fractal the flip/no-flip boundary of a stored map is.

Three measures: the uncertainty exponent from fresh samples computed on the cluster (f(eps) of
eps-uncertain starts, a power law and the fat-fractal law fitted), the box-counting dimension
of the stored map's boundary at several box sizes, and the basin entropy.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from pipeline.cli.jobs import cluster_settings
from pipeline.cli.options import CommandError, OutOpt, SchedulerOpt, StoreArg, WorkersOpt
from pipeline.cli.progress import JobProgress, terminal
from pipeline.cli.reports import say_cluster_started
from pipeline.cli.stores import default_out, open_store_map, reads_store, stem

if TYPE_CHECKING:
    import numpy as np

    from pipeline.experiments import BasinEntropy, BoxCount

__all__ = ["COMMANDS", "dimension", "outcome_bands"]

BANDS = 5  # flip-time classes for the multi-basin entropy: t_max / 5 wide, plus "no flip"


def outcome_bands(flip_time: np.ndarray, t_max: float, bands: int = BANDS) -> np.ndarray:
    """Outcome classes of flip times (s): 0 no flip by t_max, k = 1..bands the k-th time band."""
    import numpy as np

    finite = np.isfinite(flip_time)
    index = np.floor(np.where(finite, flip_time, 0.0) / t_max * bands).astype(np.int64)
    return np.where(finite, 1 + np.clip(index, 0, bands - 1), 0)


@reads_store
def dimension(
    store: StoreArg,
    window: Annotated[
        str | None, typer.Option(help="A zoom window named in the store's job (default: all).")
    ] = None,
    samples: Annotated[int, typer.Option(min=100, help="Random starts for f(ε).")] = 20000,
    eps_max: Annotated[float, typer.Option(help="Largest ε (rad).")] = 1e-1,
    eps_min: Annotated[float, typer.Option(help="Smallest ε (rad).")] = 1e-8,
    steps: Annotated[int, typer.Option(min=3, help="Values of ε, log-spaced.")] = 15,
    box: Annotated[int, typer.Option(min=2, help="Box side (cells) of the basin entropy.")] = 5,
    seed: Annotated[int, typer.Option(help="Seed of the random starts.")] = 1,
    scheduler: SchedulerOpt = None,
    workers: WorkersOpt = None,
    out: OutOpt = None,
) -> None:
    """Uncertainty exponent, fat-fractal fit, box-counting dimension and basin entropy.

    f(ε) is the fraction of random starts whose verdict (flip by t_max or not) changes when
    moved by ε in a random direction (Grebogi et al. 1983): f ~ ε^α gives D = 2 − α, and
    f = f₀ + A ε^β with f₀ > 0 is a fat fractal (Heyl). The starts run on the job's cluster
    (or --scheduler/--workers) with the job's physics, flip rule and tolerances.
    """
    import numpy as np

    from pipeline.compute import cluster_client, uncertain_starts
    from pipeline.experiments import (
        fit_uncertainty,
        plot_uncertainty,
        uncertainty_starts,
    )
    from pipeline.pictures import window_cells

    if not (0 < eps_min < eps_max <= 0.5):
        raise CommandError(f"--eps-min/--eps-max: expected 0 < min < max <= 0.5, got {eps_min}, "
                           f"{eps_max}")  # fmt: skip
    levels, info = open_store_map(store)
    if window is not None and window not in info.zooms:
        known = ", ".join(sorted(info.zooms)) or "none"
        raise CommandError(f"--window: the store's job has no zoom {window!r} (it has: {known})")
    area = info.zooms[window] if window is not None else info.extent
    cells = window_cells(levels[0], area)["flip_time"].values
    if np.isnan(cells).any():
        raise CommandError(f"{store}: {np.isnan(cells).mean():.1%} of the cells in the window "
                           "are not computed yet (dpfractal resume first)")  # fmt: skip
    job = info.job
    epsilons = np.geomspace(eps_max, eps_min, steps)
    name = window or "whole map"
    terminal().print(f"{stem(store)}, {name}: θ1 {area.theta1[0]:.4g}..{area.theta1[1]:.4g}, "
                  f"θ2 {area.theta2[0]:.4g}..{area.theta2[1]:.4g} rad; {cells.shape[1]} x "
                  f"{cells.shape[0]} stored cells")  # fmt: skip

    flips = np.isfinite(cells).astype(np.int8)
    counted = _box_count(flips)
    entropies = _entropies(cells, info.t_max, box)
    starts = uncertainty_starts((area.theta1, area.theta2), epsilons, samples, seed)
    with cluster_client(cluster_settings(job, scheduler, workers), say_cluster_started) as client:
        with JobProgress(f"f(ε) {name}") as progress:
            table = uncertain_starts(job, starts, client, progress)
    fit = fit_uncertainty(epsilons, table, seed=seed)
    measured = zip(fit.epsilons, fit.fractions, strict=True)
    terminal().print("f(ε): " + ", ".join(f"{e:.2g}: {f:.4g}" for e, f in measured))
    terminal().print(f"power law f ~ ε^α: α = {fit.alpha:.3f} ± {fit.alpha_error:.3f}, "
                  f"D = 2 − α = {fit.dimension:.3f} ± {fit.alpha_error:.3f}")  # fmt: skip
    terminal().print(f"fat fractal f = f₀ + A ε^β: f₀ = {fit.f0:.3g} ± {fit.f0_error:.2g} "
                  f"({fit.f0_significance:.1f} σ), A = {fit.amplitude:.3g}, "
                  f"β = {fit.beta:.3f} ± {fit.beta_error:.3f}")  # fmt: skip
    local = ", ".join(f"{e:.2g}: {a:.2f}" for e, a in zip(fit.epsilons[1:], fit.local_alpha,
                                                           strict=False))  # fmt: skip
    terminal().print(f"local α (slope over two steps of ε, at its middle ε): {local}")
    terminal().print(f"f₀ ≤ {fit.f0_bound:.3g} (95 %, from f at the smallest ε alone)")
    fat = fit.f0_significance > 3
    terminal().print("f₀ > 0 at 3 σ: " + ("yes, a fat fractal" if fat else "no, not at this ε"))
    folder = default_out(store, out)
    tag = f"{stem(store)}-dimension" + (f"-{window}" if window else "")
    plot = plot_uncertainty(fit, folder / f"{tag}.png", f"{stem(store)}, {name}: {samples} starts")
    summary = {
        "window": name, "samples": samples, "epsilons": fit.epsilons, "fractions": fit.fractions,
        "alpha": fit.alpha, "alpha_error": fit.alpha_error, "dimension": fit.dimension,
        "f0": fit.f0, "f0_error": fit.f0_error, "f0_bound": fit.f0_bound,
        "local_alpha": fit.local_alpha, "amplitude": fit.amplitude, "beta": fit.beta,
        "beta_error": fit.beta_error, "box_sizes": counted and counted.sizes,
        "box_counts": counted and counted.mixed,
        "box_dimension": counted and counted.dimension,
        "box_dimension_error": counted and counted.dimension_error,
        "basin_entropy": {k: {"s_b": v.s_b, "s_bb": v.s_bb, "classes": v.classes, "box": box}
                          for k, v in entropies.items()},
    }  # fmt: skip
    record = Path(plot).with_suffix(".json")
    record.write_text(json.dumps(summary, indent=1, default=_plain))
    terminal().print(f"wrote {plot}\nwrote {record}")


def _box_count(flips: np.ndarray) -> BoxCount | None:
    from pipeline.experiments import box_count

    terminal().print("box counting of the flip/no-flip boundary (box side in cells: boxes on it):")
    try:
        counted = box_count(flips)
    except ValueError as exc:  # too few cells, or one outcome only: nothing to count
        terminal().print(f"  not measured: {exc}")
        return None
    pairs = zip(counted.sizes, counted.mixed, strict=True)
    terminal().print("  " + ", ".join(f"{size}: {n}" for size, n in pairs))
    slopes = ", ".join(f"{d:.3f}" for d in counted.local)
    terminal().print(f"  local dimension between sizes: {slopes}")
    terminal().print(f"  D_box = {counted.dimension:.3f} ± {counted.dimension_error:.3f}")
    return counted


def _entropies(cells: np.ndarray, t_max: float, box: int) -> dict[str, BasinEntropy]:
    import numpy as np

    from pipeline.experiments import basin_entropy

    classes = {
        "flip / no flip": np.isfinite(cells).astype(np.int8),
        f"no flip + {BANDS} flip-time bands": outcome_bands(cells, t_max),
    }
    found = {}
    for label, labels in classes.items():
        try:
            found[label] = entropy = basin_entropy(labels, box)
        except ValueError as exc:
            terminal().print(f"basin entropy, {label}: not measured: {exc}")
            continue
        verdict = "fractal (S_bb > ln 2)" if entropy.fractal_by_criterion else "S_bb <= ln 2"
        terminal().print(f"basin entropy, {label} ({entropy.classes} classes, {box}x{box} boxes): "
                      f"S_b = {entropy.s_b:.4f}, S_bb = {entropy.s_bb:.4f}: {verdict}")  # fmt: skip
    return found


def _plain(value: object) -> object:
    return value.item() if hasattr(value, "item") else str(value)


# (command, an example for its --help), registered by cli/app.py.
COMMANDS = [(dimension, "dpfractal dimension out/seed-10M.zarr --window upper-bud --workers 2")]
