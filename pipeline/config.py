"""Job configs: typed, immutable pydantic models loaded from YAML.

A job splits into what determines the result (physics, flip, grid windows and resolution,
integrator; hashed by `Job.result_hash`) and how it is executed (tile size, store path, cluster,
zooms; not hashed, so they may change between runs of the same job).
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    StrictBool,
    StrictFloat,
    StrictInt,
    StrictStr,
    ValidationError,
    field_validator,
    model_validator,
)

from pipeline.angles import check_range, parse_angle, parse_range
from pipeline.chaos_settings import Chaos, check_chaos_used
from pipeline.cluster_settings import Cluster
from pipeline.config_file import describe_errors, read_config_file, resolve_paths
from pipeline.errors import ConfigError
from pipeline.locations import Location, parse_location, public_options
from pipeline.metric_config import DEFAULT_METRICS, Certainty, MetricName, check_metrics
from pipeline.sweep_settings import SweepAxes, parse_sweep, sweep_spec, swept_physics

# The kernels (numba) are imported by the methods that need them, not to read a config: a
# config error is reported without loading numba (tests/test_startup.py).
if TYPE_CHECKING:
    import kernels

__all__ = [
    "AngleRange",
    "Certainty",
    "Cluster",
    "ConfigError",
    "Flip",
    "Grid",
    "Integrator",
    "Job",
    "MetricName",
    "Physics",
    "Zoom",
    "load_job",
]


Angle = Annotated[float, BeforeValidator(parse_angle)]
PositiveInt = Annotated[StrictInt, Field(gt=0)]
PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False, strict=True)]
Tolerance = Annotated[float, Field(gt=0, lt=1, strict=True)]


AngleRange = Annotated[
    tuple[float, float], BeforeValidator(parse_range), AfterValidator(check_range)
]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Physics(_Model):
    """The pendulum: `point` masses on light rods or uniform `rod`s; SI units (m/s², m, kg)."""

    model: Literal["point", "rod"]
    g: PositiveFloat = 9.81
    length: PositiveFloat = 1.0
    mass: PositiveFloat = 1.0
    mass2: PositiveFloat | None = None
    length2: PositiveFloat | None = None

    def pendulum(self) -> kernels.Pendulum:
        """The kernels' value for this physics: the one place a config becomes kernel input."""
        import kernels

        return kernels.Pendulum(
            model=self.model,
            g=self.g,
            length=self.length,
            mass=self.mass,
            length2=self.length2,
            mass2=self.mass2,
        )


class Flip(_Model):
    """What counts as a flip: which pendulum passes which angle (rad) before t_max (s)."""

    pendulum: Literal["second", "first", "either"] = "second"
    angle: Angle = math.pi
    t_max: PositiveFloat

    @field_validator("angle")
    @classmethod
    def _pi_or_two_pi(cls, angle: float) -> float:
        for allowed in (math.pi, 2 * math.pi):
            if math.isclose(angle, allowed, rel_tol=1e-9):
                return allowed  # snap 3.14159265359 to math.pi so the hash is stable
        raise ValueError(f"must be pi or 2*pi, got {angle}")


def _pair(value: Any) -> Any:
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise ValueError("must be a list of two integers [along theta1, along theta2]")
    return value


def _tile_pair(value: Any) -> Any:
    if isinstance(value, int) and not isinstance(value, bool):
        return (value, value)
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise ValueError(
            "must be an integer or a list of two integers [along theta1, along theta2]"
        )
    return value


class Grid(_Model):
    """Cell-centred grid: windows in rad, resolution [n1 along theta1, n2 along theta2]."""

    theta1: AngleRange
    theta2: AngleRange
    resolution: Annotated[tuple[PositiveInt, PositiveInt], BeforeValidator(_pair)]
    tile: Annotated[tuple[PositiveInt, PositiveInt], BeforeValidator(_tile_pair)] = (256, 256)

    @property
    def tile_shape(self) -> tuple[int, int]:
        """(rows along theta2, columns along theta1) of one tile, clipped to the grid."""
        return (min(self.tile[1], self.resolution[1]), min(self.tile[0], self.resolution[0]))

    @property
    def shape(self) -> tuple[int, int]:
        """(rows along theta2, columns along theta1) of the whole map."""
        return (self.resolution[1], self.resolution[0])


class Integrator(_Model):
    """Integrator tolerances passed to the kernel; None keeps the kernel's defaults."""

    rtol: Tolerance | None = None
    atol: Tolerance | None = None

    def effective(self, pendulum: str) -> dict[str, float]:
        """The tolerances the kernel will use: the kernel's default for the flip rule if unset."""
        import kernels

        default = kernels.default_tolerance(pendulum)
        return {
            "rtol": default if self.rtol is None else self.rtol,
            "atol": default if self.atol is None else self.atol,
        }


class Zoom(_Model):
    """A named sub-window (rad) for the picture commands."""

    theta1: AngleRange
    theta2: AngleRange


StoreOption = StrictStr | StrictBool | StrictInt | StrictFloat


class Job(_Model):
    """One map to compute.

    `store` is an absolute Path for a local store, or an object-store URL (`s3://bucket/path`);
    `store_options` say how to reach it (endpoint, region, credentials, ...; obstore's keys),
    besides the service's usual environment variables. Credentials among them are never saved
    with the job (`saved_config`).
    """

    physics: Physics
    flip: Flip
    grid: Grid
    integrator: Integrator = Integrator()
    metrics: Annotated[tuple[MetricName, ...], AfterValidator(check_metrics)] = DEFAULT_METRICS
    chaos: Chaos = Chaos()
    _chaos_used = model_validator(mode="after")(check_chaos_used)
    certainty: Certainty = Certainty()
    store: Path | str
    store_options: dict[str, StoreOption] = Field(default={}, repr=False)  # may hold secrets
    cluster: Cluster = Cluster(workers="auto")
    zooms: dict[str, Zoom] = {}
    # Maps over one or two physical parameters, one store (pipeline/sweep_settings.py).
    sweep: Annotated[SweepAxes | None, BeforeValidator(parse_sweep)] = None

    @field_validator("store", mode="before")
    @classmethod
    def _location(cls, value: Any) -> Location:
        if isinstance(value, str | Path):
            return parse_location(value)
        raise ValueError("must be a path or a URL")

    def saved_config(self) -> dict[str, Any]:
        """The job as JSON-ready data to keep in its store: without any credential."""
        config = self.model_dump(mode="json")
        config["store_options"] = public_options(self.store_options)
        if "certainty" not in self.metrics:
            del config["certainty"]  # its settings are not the job's unless it is chosen
        if self.sweep is None:
            del config["sweep"]  # a job without a sweep saves what it always saved
        for name in swept_physics(self.sweep):
            del config["physics"][name]  # the sweep's values, not physics', are the maps'
        return config

    def result_spec(self) -> dict[str, Any]:
        """The settings that determine the result, as plain JSON-ready data."""
        physics = self.physics.model_dump(mode="json")
        # Equal arms written out or left implicit are the same pendulum.
        physics["mass2"] = physics["mass2"] if physics["mass2"] is not None else physics["mass"]
        physics["length2"] = (
            physics["length2"] if physics["length2"] is not None else physics["length"]
        )
        grid = self.grid.model_dump(mode="json", exclude={"tile"})
        for name in swept_physics(self.sweep):
            del physics[name]  # each map's value is in the sweep
        return (
            {
                "physics": physics,
                "flip": self.flip.model_dump(mode="json"),
                "grid": grid,
                # The tolerances actually used, so a change of the kernel's defaults is a change
                # of the result (a store made with other defaults is not resumed).
                "integrator": self.integrator.effective(self.flip.pendulum),
            }
            | self._metrics_spec()
            | sweep_spec(self.sweep)
        )

    def _metrics_spec(self) -> dict[str, Any]:
        # Left out for the default, so a flip-time-only job keeps the hash it always had.
        if self.metrics == DEFAULT_METRICS:
            return {}
        return (
            {"metrics": sorted(self.metrics)}
            | self.chaos.spec(self.metrics, self.physics)
            | self.certainty.spec(self.metrics)
        )

    def result_hash(self) -> str:
        """sha256 of the canonical JSON of `result_spec()`."""
        canonical = json.dumps(self.result_spec(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canonical.encode()).hexdigest()

    def kernel_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for `kernels.flip_times` (everything but the angles)."""
        return {
            "physics": self.physics.pendulum(),
            "t_max": self.flip.t_max,
            "pendulum": self.flip.pendulum,
            "flip_angle": self.flip.angle,
        } | self.integrator.effective(self.flip.pendulum)

    def island_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for `kernels.never_flips` and `island_margin` (all but the angles)."""
        return {"physics": self.physics.pendulum(), "pendulum": self.flip.pendulum}


def load_job(source: str | Path | Mapping[str, Any], base_dir: str | Path | None = None) -> Job:
    """Read and validate a job from a YAML file or a mapping.

    A relative `store` resolves against the YAML file's folder, or `base_dir` (default: the
    current folder) for a mapping. Raises ConfigError with the offending field's dotted path.
    """
    if isinstance(source, Mapping):
        data: Any = dict(source)
        folder = Path(base_dir) if base_dir is not None else Path.cwd()
    else:
        path = Path(source)
        data = read_config_file(path)
        folder = Path(base_dir) if base_dir is not None else path.parent
    if not isinstance(data, Mapping):
        raise ConfigError("config: must be a mapping of sections (physics, flip, grid, ...)")
    data = resolve_paths(dict(data), folder)
    try:
        return Job.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(describe_errors(exc, Job)) from None
