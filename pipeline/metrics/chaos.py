"""The chaos-indicator metrics: Lyapunov exponent, MEGNO and the number of flips per cell.

All three come from one variational integration (`kernels.chaos_indicators`) over the whole
horizon, island cells included: a tile asking for two or three of them integrates once (the
last few results are kept, keyed by the job's result hash and the cells' angles).
"""

from __future__ import annotations

import hashlib
import threading
from collections.abc import Mapping

import numpy as np
import numpy.typing as npt

import kernels
from pipeline.config import Job
from pipeline.metrics.base import ArraySpec, Cells, Metric

__all__ = ["FLIPS", "LYAPUNOV", "MEGNO", "REGULAR_MEGNO", "chaos_values"]

# <Y> below this: regular (quasi-periodic) over the horizon; above: chaotic. Quasi-periodic
# orbits tend to 2 (0 for isochronous ones), chaotic ones grow about lambda t / 2. Over 200 s
# random seed starts split with a gap between 2 and 3 (README, "Chaos indicators"); at 25 s the
# same threshold calls 0.02 % of the 200-s-regular starts chaotic.
REGULAR_MEGNO = 2.5

_CACHE: dict[tuple[str, bytes], dict[str, npt.NDArray]] = {}
_LOCK = threading.Lock()
_CACHE_TILES = 8


def _key(job: Job, theta1: Cells, theta2: Cells) -> tuple[str, bytes]:
    digest = hashlib.sha256(np.ascontiguousarray(theta1).tobytes())
    digest.update(np.ascontiguousarray(theta2).tobytes())
    return job.result_hash(), digest.digest()


def chaos_values(job: Job, theta1: Cells, theta2: Cells) -> dict[str, npt.NDArray]:
    """lyapunov (1/s), megno and flips of flat cell centres (rad), integrated once per tile."""
    key = _key(job, theta1, theta2)
    with _LOCK:
        cached = _CACHE.get(key)
    if cached is not None:
        return cached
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
    values = {"lyapunov": lyapunov, "megno": megno, "flips": flips}
    with _LOCK:
        # A few tiles' worth: one per worker thread in flight; the oldest goes first.
        while len(_CACHE) >= _CACHE_TILES:
            del _CACHE[next(iter(_CACHE))]
        _CACHE[key] = values
    return values


def _pick(name: str):
    def compute(job: Job, theta1: Cells, theta2: Cells) -> Mapping[str, npt.NDArray]:
        return {name: chaos_values(job, theta1, theta2)[name]}

    return compute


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
    check=_check_present("lyapunov"),
    kernels=("chaos_indicators",),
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
    check=_check_present("megno"),
    kernels=("chaos_indicators",),
)

FLIPS = Metric(
    name="flips",
    arrays=(
        ArraySpec(
            "flips", "int32", -1, "passes of the watched pendulum over the flip angle by t_max"
        ),
    ),
    compute=_pick("flips"),
    check=_check_present("flips", minimum=0),
    kernels=("chaos_indicators",),
)
