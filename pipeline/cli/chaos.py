"""The chaos-indicator pictures (`render --metric`) and the buds investigation (`dpfractal buds`).

Thin wrappers: they check that the store holds what they draw, call `pipeline.pictures` and
`pipeline.experiments`, and report what they wrote.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from pipeline.cli.options import CommandError, OutOpt, StoreArg
from pipeline.cli.progress import step_bar, terminal
from pipeline.cli.reports import say_sizes_skipped
from pipeline.cli.stores import default_out, open_store_map, reads_store, stem
from pipeline.locations import Location

if TYPE_CHECKING:
    import numpy as np
    import xarray as xr

    from pipeline.pictures import MapInfo, Window

__all__ = ["COMMANDS", "buds", "write_metric_renders"]

_RUN_WITH = "run a job with metrics: [flip_time, lyapunov, megno, flips]"


def _require(dataset: xr.Dataset, store: Location | str, names: tuple[str, ...]) -> None:
    for name in names:
        if name not in dataset:
            raise CommandError(f"{store}: the store holds no {name} ({_RUN_WITH})")


def write_metric_renders(
    store: Location | str,
    levels: list[xr.Dataset],
    info: MapInfo,
    metric: str,
    out: Path | None,
    sizes: list[int],
    native: bool,
    window: Window | None = None,
    label: str | None = None,
) -> None:
    """Render one stored chaos metric (window or whole map) at the sizes asked for, plus its key."""
    from pipeline.pictures import Frame, cells_window, fit_size, window_cells, write_png
    from pipeline.pictures.metric_maps import (
        METRIC_NAMES,
        aggregate_metric,
        metric_scale,
        shade_metric,
        write_metric_key,
    )

    if metric not in METRIC_NAMES:
        known = ", ".join(("flip_time", *METRIC_NAMES))
        raise CommandError(f"--metric: expected one of {known}, got {metric!r}")
    _require(levels[0], store, (metric,))
    cells = window_cells(levels[0], window) if window is not None else levels[0]
    window = cells_window(cells) if window is not None else info.extent
    # One scale for every window of a map (its top from the whole map), so zooms compare.
    whole = levels[0][metric].load()
    scale = metric_scale(
        metric, whole.where(whole >= 0) if metric == "flips" else whole, info.t_max
    )
    array = cells[metric]
    shown = array.where(array >= 0) if metric == "flips" else array
    shape = array.shape
    frames = [Frame(window, *fit_size(shape, s)) for s in sizes if s < max(shape)]
    say_sizes_skipped(sizes, max(shape), native)
    if native:
        frames.append(Frame(window, *fit_size(shape, None)))
    frames = list(dict.fromkeys(frames))
    folder = default_out(store, out)
    tag = f"-{label}" if label else ""
    with step_bar() as progress:
        task = progress.add_task(f"rendering {metric}", total=len(frames))
        for frame in frames:
            rgba = shade_metric(aggregate_metric(levels[0][metric], frame), scale)[::-1]
            name = f"{stem(store)}{tag}-{metric}-{frame.width}x{frame.height}.png"
            path = write_png(rgba, folder / name)
            progress.advance(task)
            terminal().print(f"wrote {path}")
    key = write_metric_key(scale, folder / f"{stem(store)}-legend-{metric}.png")
    terminal().print(f"wrote {key}")
    pending = float(shown.isnull().mean())
    terminal().print(f"{pending:.2%} of the cells in view are not computed yet (shown grey)")


def _start_of(values: np.ndarray, rows: np.ndarray, cols: np.ndarray, target: float) -> int:
    import numpy as np

    # The cell of the set whose value lies nearest the target (a typical member).
    return int(np.argmin(np.abs(values[rows, cols] - target)))


@reads_store
def buds(
    store: StoreArg,
    out: OutOpt = None,
    min_cells: Annotated[
        int, typer.Option(help="Smallest no-flip region counted as a bud (cells).")
    ] = 50,
    depth: Annotated[
        float,
        typer.Option(
            help="How far (fraction of the map's deepest energy below the island's threshold) "
            "a no-flip region must reach to count as a bud rather than the island's edge."
        ),
    ] = 0.25,
    section_time: Annotated[
        float, typer.Option(help="Length of the trajectories of the Poincaré sections (s).")
    ] = 400.0,
) -> None:
    """Find the buds (never flip, outside the energy island), measure them, compare with the sea."""
    import numpy as np

    import kernels
    from pipeline.experiments import QUANTILES, measure_buds, plot_buds
    from pipeline.metrics import REGULAR_MEGNO, STATUS_PENDING

    if min_cells < 1 or not 0 < section_time <= 1e4 or not 0 <= depth <= 1:
        raise CommandError(
            "--min-cells must be at least 1, --depth in [0, 1] and --section-time in (0, 1e4] s"
        )
    levels, info = open_store_map(store)
    data = levels[0]
    _require(data, store, ("megno", "lyapunov"))
    status = data["status"].values
    if (pending := int((status == STATUS_PENDING).sum())) > 0:
        raise CommandError(f"{store}: {pending} cells not computed yet; dpfractal resume {store}")
    megno, lyapunov = data["megno"].values, data["lyapunov"].values
    theta1, theta2 = data["theta1"].values, data["theta2"].values
    margin = kernels.island_margin(
        theta1[None, :], theta2[:, None], info.physics, pendulum=info.pendulum
    )
    report = measure_buds(
        status, megno, lyapunov, margin, theta1, theta2, REGULAR_MEGNO, min_cells, depth
    )
    if not report.buds:
        raise CommandError(f"{store}: no no-flip region of {min_cells} cells away from the island")
    bud = report.buds[0]
    i = _start_of(megno, bud.rows, bud.cols, float(np.median(megno[bud.rows, bud.cols])))
    bud_start = (float(theta1[bud.cols[i]]), float(theta2[bud.rows[i]]))
    folder = default_out(store, out)
    flip_time = data["flip_time"].values
    with step_bar() as progress:
        progress.add_task("Poincaré sections", total=None)
        figure, starts = plot_buds(
            report, flip_time, megno, theta1, theta2, info.physics, bud_start, info.t_max,
            folder / f"{stem(store)}-buds.png", section_time,
        )  # fmt: skip
    q = "/".join(f"{int(100 * p)}" for p in QUANTILES)
    for b in report.buds:
        terminal().print(
            f"bud {b.label} at θ = ({b.centre[0]:+.3f}, {b.centre[1]:+.3f}): {len(b.rows)} cells, "
            f"{b.area:.4f} rad² ({b.fraction:.3%} of the map); regular (MEGNO < "
            f"{REGULAR_MEGNO:g}): {b.regular:.1%}; MEGNO q{q}: {_fmt(b.megno)}; "
            f"λ (1/s) q{q}: {_fmt(b.lyapunov)}"
        )
    if (e := report.edge) is not None:
        terminal().print(
            f"island edge (other no-flip regions): {len(e.rows)} cells, {e.area:.4f} rad² "
            f"({e.fraction:.3%}); regular: {e.regular:.1%}; MEGNO q{q}: {_fmt(e.megno)}; "
            f"λ (1/s) q{q}: {_fmt(e.lyapunov)}"
        )
    terminal().print(
        f"chaotic sea (cells that flip): {report.sea_cells} cells; regular: "
        f"{report.sea_regular:.1%}; MEGNO q{q}: {_fmt(report.sea_megno)}; "
        f"λ (1/s) q{q}: {_fmt(report.sea_lyapunov)}"
    )
    terminal().print(f"{report.dropped} smaller no-flip regions (< {min_cells} cells) left out")
    summary = folder / f"{stem(store)}-buds.json"
    summary.write_text(json.dumps(_as_json(report, starts), indent=1))
    terminal().print(f"wrote {figure}\nwrote {summary}")


def _fmt(values: tuple[float, ...]) -> str:
    return " ".join(f"{v:.3g}" for v in values)


def _as_json(report, starts) -> dict:  # type: ignore[no-untyped-def]
    from pipeline.experiments import QUANTILES

    def entry(b) -> dict:  # type: ignore[no-untyped-def]
        return {
            "cells": len(b.rows), "area_rad2": b.area, "fraction_of_map": b.fraction,
            "centre": b.centre, "regular_fraction": b.regular,
            "megno_quantiles": b.megno, "lyapunov_quantiles": b.lyapunov,
        }  # fmt: skip

    return {
        "quantiles": QUANTILES,
        "megno_threshold": report.threshold,
        "buds": [entry(b) for b in report.buds],
        "island_edge": entry(report.edge) if report.edge is not None else None,
        "dropped_regions": report.dropped,
        "sea": {
            "cells": report.sea_cells,
            "regular_fraction": report.sea_regular,
            "megno_quantiles": report.sea_megno,
            "lyapunov_quantiles": report.sea_lyapunov,
        },  # fmt: skip
        "section_starts": starts,
    }


# (command, an example for its --help), registered by cli/app.py.
COMMANDS = [(buds, "dpfractal buds out/buds-chaos.zarr")]
