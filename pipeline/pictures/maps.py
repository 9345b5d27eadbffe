"""Open a stored map for reading, and what its saved job says about how it was made."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import xarray as xr

import kernels
from pipeline.config import ConfigError, Job, load_job
from pipeline.metrics import DONE_ARRAY, HORIZON, STATUS_FLIPPED, STATUS_NO_FLIP
from pipeline.pictures.colours import ColourScale, Scheme
from pipeline.pictures.geometry import Window, cells_window
from pipeline.store import StoreError, StoreLocation, StoreUnavailable, open_store

__all__ = ["MapInfo", "at_horizon", "at_shorter_horizon", "open_map", "read_map_info"]


@dataclass(frozen=True)
class MapInfo:
    """A stored map's job (as saved in the store), its shape and its extent."""

    job: Job
    shape: tuple[int, int]  # (rows along θ2, columns along θ1)
    extent: Window  # outer cell edges

    @property
    def physics(self) -> kernels.Pendulum:
        return self.job.physics.pendulum()

    @property
    def pendulum(self) -> str:
        """The flip rule: which pendulum's flip the map shows."""
        return self.job.flip.pendulum

    @property
    def t_max(self) -> float:
        """The horizon, s."""
        return self.job.flip.t_max

    @property
    def zooms(self) -> Mapping[str, Window]:
        """The job's named zoom windows (rad)."""
        return {name: Window(z.theta1, z.theta2) for name, z in self.job.zooms.items()}

    @property
    def time_unit(self) -> float:
        """sqrt(l/g) in s."""
        return self.physics.time_unit()

    def colour_scale(
        self, scheme: Scheme = "log", cmap: str = "bmy", span: tuple[float, float] | None = None
    ) -> ColourScale:
        """The map's colour scale: by default from one sqrt(l/g) to t_max."""
        if span is None:
            span = (min(self.time_unit, self.t_max / 10), self.t_max)
        return ColourScale(scheme=scheme, span=span, time_unit=self.time_unit, cmap=cmap)


def open_map(location: StoreLocation) -> xr.Dataset:
    """Open a store's root (level 0) lazily; StoreError if it is not a flip-time store.

    Each cell is shown at its own horizon: while an extension runs, a cell still at the old
    horizon whose new flip time has landed reads as not flipped, as at that horizon.
    """
    store = open_store(location)
    if not store.exists():
        raise StoreError(f"{store.location}: no such store")
    try:
        dataset = xr.open_zarr(store.zarr_root(read_only=True), consolidated=None)
    except StoreUnavailable:
        raise
    except Exception as exc:  # zarr and xarray raise many kinds for a folder that is no store
        raise StoreError(f"{store.location}: not a zarr store ({exc})") from None
    if "flip_time" not in dataset or dataset["flip_time"].dims != ("theta2", "theta1"):
        raise StoreError(f"{store.location}: no flip_time array with dimensions (theta2, theta1)")
    return at_horizon(dataset)


def at_horizon(dataset: xr.Dataset, t_max: float | None = None) -> xr.Dataset:
    """flip_time and status of each cell as of its `horizon`, or of an earlier `t_max` (s).

    Lazy. A shorter horizon needs no integration: a cell flipped by t_max exactly when its
    first flip time is at most t_max.
    """
    if DONE_ARRAY not in dataset or (HORIZON not in dataset and t_max is None):
        return dataset
    flip_time = dataset["flip_time"]
    horizon = dataset[HORIZON] if HORIZON in dataset else xr.full_like(flip_time, np.inf)
    if t_max is not None:
        horizon = np.minimum(horizon, t_max)
    # In the stored precision: a flip just before t_max may round up to float32(t_max).
    beyond = flip_time > horizon.astype(flip_time.dtype)
    status = dataset[DONE_ARRAY]
    return dataset.assign(
        flip_time=flip_time.where(~beyond, np.inf).assign_attrs(flip_time.attrs),
        status=status.where(~(beyond & (status == STATUS_FLIPPED)), STATUS_NO_FLIP)
        .astype(status.dtype)
        .assign_attrs(status.attrs),
    )


def read_map_info(dataset: xr.Dataset) -> MapInfo:
    """The saved job, shape and extent of a map opened with `open_map` (or `xr.open_zarr`)."""
    config = dataset.attrs.get("config")
    if not isinstance(config, Mapping):
        raise StoreError("the store's attributes do not describe its job (no config)")
    try:
        job = load_job(config)
    except ConfigError as exc:
        raise StoreError(f"the store's attributes do not describe its job ({exc})") from None
    return MapInfo(job=job, shape=tuple(dataset["flip_time"].shape), extent=cells_window(dataset))


def at_shorter_horizon(
    levels: list[xr.Dataset], info: MapInfo, t_max: float
) -> tuple[list[xr.Dataset], MapInfo]:
    """The map as of an earlier horizon t_max (s), from its full-resolution level alone (a
    coarser level's blocks mix flip times, so they cannot say which flipped by t_max).

    ValueError for a t_max beyond what the map holds (that needs `dpfractal extend`).
    """
    if not (0 < t_max <= info.t_max):
        longer = f"; a longer one: dpfractal extend STORE --t-max {t_max:g}" if t_max > 0 else ""
        raise ValueError(f"the map holds flips up to {info.t_max:g} s, got {t_max:g}{longer}")
    flip = info.job.flip.model_copy(update={"t_max": t_max})
    job = info.job.model_copy(update={"flip": flip})
    return [at_horizon(levels[0], t_max)], dataclasses.replace(info, job=job)
