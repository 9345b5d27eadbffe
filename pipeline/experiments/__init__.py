"""The seed's experiments that need no store: the energetics map, and two nearby pendulums
parting (the perturbation experiment). They take a `kernels.Pendulum` and write figures.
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
    "BasinEntropy",
    "BoxCount",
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
    "fit_growth_rate",
    "island_equation",
    "plot_divergence",
    "plot_energetics",
    "state_separation",
    "swing_frames",
    "write_swing_gif",
]
