"""The energy island for pictures: `kernels.island_margin` on a job's physics mapping."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

import kernels

_PHYSICS_KEYS = ("model", "g", "length", "mass", "length2", "mass2")


def physics_kwargs(physics: Mapping[str, Any]) -> dict[str, Any]:
    """The keyword arguments of `kernels.coefficients` found in a physics mapping."""
    return {k: physics[k] for k in _PHYSICS_KEYS if physics.get(k) is not None}


def time_unit(physics: Mapping[str, Any]) -> float:
    """sqrt(l/g) in s, the natural time unit (l of the first arm)."""
    return math.sqrt(float(physics.get("length", 1.0)) / float(physics.get("g", 9.81)))


def potential_coefficients(physics: Mapping[str, Any]) -> tuple[float, float]:
    """(P, Q) in J of the potential V = -P cos θ1 - Q cos θ2."""
    *_, p, q = kernels.coefficients(**physics_kwargs(physics))
    return p, q


def energy_at_rest(
    theta1: npt.ArrayLike, theta2: npt.ArrayLike, physics: Mapping[str, Any]
) -> npt.NDArray[np.float64]:
    """Energy (J) of a start at rest at angles θ1, θ2 (rad)."""
    p, q = potential_coefficients(physics)
    return -p * np.cos(theta1) - q * np.cos(theta2)


def island_margin(
    theta1: npt.ArrayLike,
    theta2: npt.ArrayLike,
    physics: Mapping[str, Any],
    pendulum: str = "second",
) -> npt.NDArray[np.float64]:
    """How far (J) a start at rest lies inside the island: > 0 inside, <= 0 outside."""
    if pendulum not in kernels.PENDULUMS:
        raise ValueError(f"flip.pendulum: expected one of {kernels.PENDULUMS}, got {pendulum!r}")
    return kernels.island_margin(theta1, theta2, pendulum=pendulum, **physics_kwargs(physics))
