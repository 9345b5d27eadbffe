"""The job's `chaos:` section: settings of the variational integration behind the chaos metrics.

Kept beside `config` (which holds it as `Job.chaos`) and part of the result only when the job
asks for one of `CHAOS_METRICS`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Any

from pydantic import BaseModel, ConfigDict, Field

if TYPE_CHECKING:  # imported by `effective`, so that reading a config loads no numba
    import kernels

__all__ = ["CHAOS_METRICS", "Chaos", "check_chaos_used"]

# The metrics of the variational integration (kernels.chaos_indicators), set by `chaos:`.
CHAOS_METRICS = frozenset({"lyapunov", "megno", "flips"})

_Tolerance = Annotated[float, Field(gt=0, lt=1, strict=True)]
_Seconds = Annotated[float, Field(gt=0, allow_inf_nan=False, strict=True)]


class Chaos(BaseModel):
    """The variational integration behind lyapunov, megno and flips.

    rtol, atol: its tolerances (None: `kernels.CHAOS_TOLERANCE`); renormalise: the Benettin
    interval in s (None: the pendulum's time scale sqrt(C/Q); it changes only rounding).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    rtol: _Tolerance | None = None
    atol: _Tolerance | None = None
    renormalise: _Seconds | None = None

    def effective(self, physics: kernels.Pendulum) -> dict[str, float]:
        """The settings the kernel will use, defaults written out."""
        import kernels

        return {
            "rtol": kernels.CHAOS_TOLERANCE if self.rtol is None else self.rtol,
            "atol": kernels.CHAOS_TOLERANCE if self.atol is None else self.atol,
            "renormalise": (
                kernels.default_renormalisation(physics)
                if self.renormalise is None
                else self.renormalise
            ),
        }

    def spec(self, metrics: tuple[str, ...], physics: Any) -> dict[str, Any]:
        """{"chaos": effective settings} for a result spec, or {} when no metric uses them.

        `physics`: the job's `config.Physics`.
        """
        if not CHAOS_METRICS & set(metrics):
            return {}
        return {"chaos": self.effective(physics.pendulum())}

    def kernel_kwargs(self, physics: kernels.Pendulum, flip: Any) -> dict[str, Any]:
        """Keyword arguments for `kernels.chaos_indicators`: the physics, the flip rule of
        `flip` (a `config.Flip`: its horizon and the pendulum and angle whose passes count) and
        these settings."""
        return {
            "physics": physics,
            "t_max": flip.t_max,
            "pendulum": flip.pendulum,
            "flip_angle": flip.angle,
        } | self.effective(physics)


def check_chaos_used(job: Any) -> Any:
    """A job's model validator: ValueError when `chaos:` settings are given but unused."""
    if job.chaos != Chaos() and not CHAOS_METRICS & set(job.metrics):
        raise ValueError(
            "chaos: settings for the lyapunov, megno and flips metrics, but metrics names none "
            "of them"
        )
    return job
