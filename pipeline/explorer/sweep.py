"""A sweep's store as the explorer shows it: one of its maps at a time, picked by value.

A sweep's arrays lead with its parameters (`mass2`, or `mass2, length2`); each slice is one map,
read as the standalone job it equals (`pipeline.sweep_maps.map_jobs`), so the hover readout, the
pendulum panel and the key use that map's own physics, while the colours come from the one
scale `dpfractal render` shares across the sweep (`pipeline.pictures.sweeps.shared_scale`). A
map is named by its values, `mass2=2, length2=0.5` as `dpfractal status` labels it, matched to
the stored values.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import xarray as xr

from pipeline.config import Job
from pipeline.pictures import ColourScale, MapInfo, at_horizon, cells_window
from pipeline.pictures.colours import Scheme
from pipeline.pictures.sweeps import SweepMap, shared_scale
from pipeline.store import StoreError, StoreLocation, open_store, saved_job
from pipeline.store.layout import read_attributes
from pipeline.sweep_maps import map_jobs, map_label
from pipeline.sweep_settings import sweep_dims

__all__ = ["Sweep", "SweepAxis", "open_sweep", "parse_choice", "pick_map"]

# A typed value matches a stored one this close: `dpfractal status` prints six significant
# digits (`:g`), and a label pasted from it names its map (tests/test_explorer_sweep.py).
MATCH_REL = 1e-5


@dataclass(frozen=True)
class SweepAxis:
    """One swept parameter as a leading dimension of the store: its name and stored values."""

    dim: str  # `mass2`
    values: tuple[float, ...]

    def label(self, i: int) -> str:
        return f"{self.dim} = {self.values[i]:g}"

    def index(self, text: str) -> int:
        """The position of the value `text` names; ValueError naming the values there are."""
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        exact = [i for i, v in enumerate(self.values) if v == value]
        near = exact or [
            i for i, v in enumerate(self.values) if math.isclose(v, value, rel_tol=MATCH_REL)
        ]
        if len(near) != 1:
            known = ", ".join(f"{v:g}" for v in self.values)
            raise ValueError(
                f"{self.dim}={text.strip()} is not a map of the sweep (its {self.dim}: {known})"
            )
        return near[0]


def parse_choice(text: str) -> dict[str, str]:
    """`mass2=2, length2=0.5` as parameter -> value text; ValueError for a malformed one."""
    choice = {}
    for part in text.split(","):
        name, equals, value = part.partition("=")
        if not (equals and name.strip() and value.strip()):
            raise ValueError(f"expected PARAMETER=VALUE[,PARAMETER=VALUE], got {text!r}")
        choice[name.strip()] = value.strip()
    return choice


def pick_map(axes: list[SweepAxis], choice: Mapping[str, str]) -> tuple[int, ...]:
    """The index of the map `choice` names; a parameter it leaves out at its first value."""
    dims = [axis.dim for axis in axes]
    for name in choice:
        if name not in dims:
            raise ValueError(
                f"{name!r} is not a parameter of the sweep (it sweeps {', '.join(dims)})"
            )
    return tuple(axis.index(choice[axis.dim]) if axis.dim in choice else 0 for axis in axes)


class Sweep:
    """A sweep's store, lazily: its axes, each map's cells and job, the shared colour scale."""

    def __init__(self, job: Job, dataset: xr.Dataset) -> None:
        assert job.sweep is not None
        self.job = job
        self.dims = sweep_dims(job.sweep)
        self.axes = [
            SweepAxis(dim, values)
            for dim, values in zip(self.dims, job.sweep.values(), strict=True)
        ]
        self.jobs = dict(map_jobs(job))
        self.dataset = at_horizon(dataset)  # each cell as of its own horizon, as open_map does
        self.first = (0,) * len(self.dims)
        self.summary = f"a sweep of {len(self.jobs)} maps over {' × '.join(self.dims)}"
        self._scales: dict[str, ColourScale] = {}

    def label(self, index: tuple[int, ...]) -> str:
        """`mass2=2, length2=0.5`: the map at `index`."""
        return map_label(self.job, index)

    def cells(self, index: tuple[int, ...]) -> xr.Dataset:
        """The map at `index` along the leading dimensions: (theta2, theta1) arrays, lazy."""
        return self.dataset.isel(dict(zip(self.dims, index, strict=True)), drop=True)

    def map_at(self, index: tuple[int, ...]) -> tuple[xr.Dataset, MapInfo]:
        """The map at `index` and its info as its standalone job's (physics, t_max, zooms)."""
        cells = self.cells(index)
        shape = tuple(cells["flip_time"].shape)
        return cells, MapInfo(job=self.jobs[index], shape=shape, extent=cells_window(cells))

    def colour_scale(self, scheme: Scheme = "log") -> ColourScale:
        """The scale `render` draws every map of the sweep on: one colour, one flip time."""
        if scheme not in self._scales:  # once: every picture asks, and a sweep has many maps
            maps = [
                SweepMap(index, self.label(index), job, self.cells(index))
                for index, job in self.jobs.items()
            ]
            self._scales[scheme] = shared_scale(maps, scheme)
        return self._scales[scheme]


def open_sweep(location: StoreLocation) -> Sweep | None:
    """The sweep a store holds; None for a store of one map, or for what is not a store (the
    map's own reader then says why)."""
    store = open_store(location)
    try:
        config = read_attributes(store).get("config")
    except StoreError:
        return None
    if not isinstance(config, dict) or config.get("sweep") is None:
        return None
    job = saved_job(location)
    dataset = xr.open_zarr(store.zarr_root(read_only=True), consolidated=None)
    dims = sweep_dims(job.sweep or {})
    if "flip_time" not in dataset or dataset["flip_time"].dims != (*dims, "theta2", "theta1"):
        raise StoreError(f"{store.location}: its flip_time does not lead with the sweep's {dims}")
    return Sweep(job, dataset)
