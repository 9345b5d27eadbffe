"""The seed's experiments that need no store: the energetics map, and two nearby pendulums
parting (the perturbation experiment). They take a `kernels.Pendulum` and write figures.
"""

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
    "Divergence",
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
