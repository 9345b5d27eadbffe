"""The seed's experiments that need no store: the energetics map, and two nearby pendulums
parting (the perturbation experiment). They take a `kernels.Pendulum` and write figures.
The buds investigation (`measure_buds`, `plot_buds`) takes a stored map's arrays from its caller.
"""

from pipeline.experiments.bud_figure import plot_buds, poincare_section
from pipeline.experiments.buds import QUANTILES, Bud, BudReport, find_buds, measure_buds
from pipeline.experiments.energetics import energy_at_rest, island_equation, plot_energetics
from pipeline.experiments.perturbation import (
    Divergence,
    diverge,
    fit_growth_rate,
    plot_divergence,
    state_separation,
    swing_frames,
    write_swing_gif,
)

__all__ = [
    "QUANTILES",
    "Bud",
    "BudReport",
    "Divergence",
    "diverge",
    "energy_at_rest",
    "find_buds",
    "fit_growth_rate",
    "island_equation",
    "measure_buds",
    "plot_buds",
    "plot_divergence",
    "plot_energetics",
    "poincare_section",
    "state_separation",
    "swing_frames",
    "write_swing_gif",
]
