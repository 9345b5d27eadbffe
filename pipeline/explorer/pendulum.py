"""One start's pendulum, for the explorer's panel: its motion from rest, sampled for playback.

The motion comes from `kernels.simulate` (the same equations as the map), over
[0, min(flip time + AFTER_FLIP_S, t_max)], at PLAYBACK_FPS samples per simulated second, so the
panel plays it in real time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

import kernels

__all__ = ["AFTER_FLIP_S", "PLAYBACK_FPS", "Swing", "swing"]

PLAYBACK_FPS = 30
AFTER_FLIP_S = 2.0  # how long the panel goes on after the flip


@dataclass(frozen=True)
class Swing:
    """Sampled motion of one start: times (s), both angles (rad, unwrapped), the flip (s)."""

    times: npt.NDArray[np.float64]
    theta1: npt.NDArray[np.float64]
    theta2: npt.NDArray[np.float64]
    flip_time: float  # inf: no flip by t_max
    lengths: tuple[float, float]  # m

    def arms(self, k: int) -> tuple[list[float], list[float]]:
        """(x, y) of the pivot, the elbow and the tip at sample k (m, y up, hanging is -y)."""
        l1, l2 = self.lengths
        a, b = self.theta1[k], self.theta2[k]
        x1, y1 = l1 * math.sin(a), -l1 * math.cos(a)
        return [0.0, x1, x1 + l2 * math.sin(b)], [0.0, y1, y1 - l2 * math.cos(b)]

    @property
    def flip_index(self) -> int | None:
        """The first sample at or after the flip; None without one in view."""
        if not math.isfinite(self.flip_time):
            return None
        return min(int(np.searchsorted(self.times, self.flip_time)), len(self.times) - 1)


def swing(
    theta1: float, theta2: float, flip_time: float, physics: kernels.Pendulum, t_max: float
) -> Swing:
    """The motion of the start (θ1, θ2) (rad) from rest up to a little after its flip (s)."""
    t_end = t_max if not math.isfinite(flip_time) else min(flip_time + AFTER_FLIP_S, t_max)
    t_end = max(t_end, 1.0 / PLAYBACK_FPS)
    times = np.linspace(0.0, t_end, max(2, round(t_end * PLAYBACK_FPS) + 1))
    states = kernels.simulate(theta1, theta2, times, physics)[0]
    lengths = (physics.length, physics.length2 or physics.length)
    return Swing(times, states[:, 0], states[:, 1], float(flip_time), lengths)
