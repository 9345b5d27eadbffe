"""Open a stored map for reading, and what its saved job says about how it was made."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import xarray as xr

import kernels
from pipeline.config import ConfigError, Job, load_job
from pipeline.pictures.colours import ColourScale, Scheme
from pipeline.pictures.geometry import Window, cells_window
from pipeline.store import StoreError, StoreLocation, open_store

__all__ = ["MapInfo", "open_map", "read_map_info"]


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
    """Open a store's root (level 0) lazily; StoreError if it is not a flip-time store."""
    store = open_store(location)
    if not store.exists():
        raise StoreError(f"{store.location}: no such store")
    try:
        dataset = xr.open_zarr(store.zarr_root(read_only=True), consolidated=None)
    except Exception as exc:  # zarr and xarray raise many kinds for a folder that is no store
        raise StoreError(f"{store.location}: not a zarr store ({exc})") from None
    if "flip_time" not in dataset or dataset["flip_time"].dims != ("theta2", "theta1"):
        raise StoreError(f"{store.location}: no flip_time array with dimensions (theta2, theta1)")
    return dataset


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
