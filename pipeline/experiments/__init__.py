"""The seed's experiments that need no store: the energetics map, and two nearby pendulums
parting (the perturbation experiment). They take a `kernels.Pendulum` and write figures.
The buds investigation (`measure_buds`, `plot_buds`) takes a stored map's arrays from its caller.
Also the pure estimators of a boundary's geometry (boundary: box counting, basin entropy;
uncertainty: the uncertainty exponent and the fat-fractal fit), fed by `dpfractal dimension`.
"""

from pipeline.experiments.boundary import (
    BasinEntropy,
    BoxCount,
    basin_entropy,
    boundary_cells,
    box_count,
    box_sizes,
)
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
from pipeline.experiments.uncertainty import (
    UncertaintyFit,
    fit_uncertainty,
    plot_uncertainty,
    uncertainty_starts,
)

__all__ = [
    "QUANTILES",
    "BasinEntropy",
    "BoxCount",
    "Bud",
    "BudReport",
    "Divergence",
    "UncertaintyFit",
    "basin_entropy",
    "boundary_cells",
    "box_count",
    "box_sizes",
    "fit_uncertainty",
    "plot_uncertainty",
    "uncertainty_starts",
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
