"""The chaos-indicator metrics: Lyapunov exponent, MEGNO and the number of flips per cell.

All three come from one variational integration (`kernels.chaos_indicators`) over the whole
horizon, island cells included. `CHAOS_INTEGRATION` does it once per tile and stores nothing:
it hands the three indicators on as scratch values (`SCRATCH_VALUES`), and each metric the job
asks for picks its own from them (`Metric.uses`); `job_metrics` adds it to a job with any of
them (tests/test_chaos_pipeline.py::test_one_integration_serves_all_three_metrics_of_a_tile).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import numpy.typing as npt

from pipeline.config import Job
from pipeline.metrics.base import SCRATCH, ArraySpec, Cells, Metric

__all__ = [
    "CHAOS_INTEGRATION",
    "FLIPS",
    "LYAPUNOV",
    "MEGNO",
    "REGULAR_MEGNO",
    "SCRATCH_VALUES",
    "chaos_values",
]

# <Y> below this: regular (quasi-periodic) over the horizon; above: chaotic. Quasi-periodic
# orbits tend to 2 (0 for isochronous ones), chaotic ones grow about lambda t / 2. Over 200 s
# random seed starts split with a gap between 2 and 3 (README, "Chaos indicators"); at 25 s the
# same threshold calls 0.02 % of the 200-s-regular starts chaotic.
REGULAR_MEGNO = 2.5

_INDICATORS = ("lyapunov", "megno", "flips")
# The scratch names the integration hands on, one per indicator.
SCRATCH_VALUES = tuple(SCRATCH + name for name in _INDICATORS)


def chaos_values(job: Job, theta1: Cells, theta2: Cells) -> dict[str, npt.NDArray]:
    """lyapunov (1/s), megno and flips of flat cell centres (rad): one integration."""
    import kernels  # here, not at import: the metrics' table needs no compiler

    lyapunov, megno, flips = kernels.chaos_indicators(
        theta1, theta2, **job.chaos.kernel_kwargs(job.physics.pendulum(), job.flip)
    )
    for name, values in (("lyapunov", lyapunov), ("megno", megno)):
        bad = ~np.isfinite(values)
        if bad.any():
            raise ValueError(
                f"the chaos kernel returned a non-finite {name} for {int(bad.sum())} of "
                f"{bad.size} cells (NaN means 'not computed' in the store)"
            )
    return {"lyapunov": lyapunov, "megno": megno, "flips": flips}


def _integrate(job: Job, theta1: Cells, theta2: Cells) -> Mapping[str, npt.NDArray]:
    return {SCRATCH + name: values for name, values in chaos_values(job, theta1, theta2).items()}


def _pick(name: str):
    def compute(
        job: Job, theta1: Cells, theta2: Cells, given: Mapping[str, npt.NDArray]
    ) -> Mapping[str, npt.NDArray]:
        return {name: given[SCRATCH + name]}

    return compute


CHAOS_INTEGRATION = Metric(
    name=SCRATCH + "chaos_integration",
    arrays=(),
    compute=_integrate,
    kernels=("chaos_indicators",),
)


def _check_present(name: str, minimum: float | None = None):
    def check(
        job: Job, theta1: Cells, theta2: Cells, values: Mapping[str, npt.NDArray]
    ) -> list[str]:
        stored = np.asarray(values[name], dtype=np.float64).ravel()
        fill = -1 if name == "flips" else None
        missing = (stored == fill) if fill is not None else np.isnan(stored)
        rules = {f"finished cells holding no {name} (a lost chunk?)": missing}
        if minimum is not None:
            rules[f"cells with {name} below {minimum:g}"] = ~missing & (stored < minimum)
        return [f"{int(bad.sum())} {what}" for what, bad in rules.items() if bad.any()]

    return check


LYAPUNOV = Metric(
    name="lyapunov",
    arrays=(
        ArraySpec(
            "lyapunov",
            "float32",
            np.float32(np.nan),
            "maximal finite-time Lyapunov exponent over [0, t_max]",
            "1/s",
        ),
    ),
    compute=_pick("lyapunov"),
    uses=(SCRATCH + "lyapunov",),
    check=_check_present("lyapunov"),
)

MEGNO = Metric(
    name="megno",
    arrays=(
        ArraySpec(
            "megno",
            "float32",
            np.float32(np.nan),
            "MEGNO <Y>(t_max): 2 quasi-periodic, about lambda t / 2 chaotic",
            "1",
        ),
    ),
    compute=_pick("megno"),
    uses=(SCRATCH + "megno",),
    check=_check_present("megno"),
)

FLIPS = Metric(
    name="flips",
    arrays=(
        ArraySpec(
            "flips", "int32", -1, "passes of the watched pendulum over the flip angle by t_max"
        ),
    ),
    compute=_pick("flips"),
    uses=(SCRATCH + "flips",),
    check=_check_present("flips", minimum=0),
)
