"""A store's horizons: the t_max each tile holds to, their history, and an extension under way.

The root attributes keep the history (`horizons`: one entry per t_max the map was computed or
extended to) and, while an extension runs, `extending` ({"from": s, "to": s}). An extension
moves the saved job to the new t_max first, then tile by tile each tile's `horizon` array,
which every tile task writes after the tile's other arrays; so a cell never claims a horizon
it was not computed to, and the saved job says where the map is heading.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from datetime import UTC, datetime
from typing import Any

import numpy as np

from pipeline.config import Job
from pipeline.metrics import HORIZON
from pipeline.store.backend import StoreLocation, job_store, open_store
from pipeline.store.layout import read_attributes
from pipeline.tiling import Tile

__all__ = [
    "EXTENDING",
    "HISTORY",
    "begin_extension",
    "extension_under_way",
    "finish_extension",
    "horizon_history",
    "tile_horizons",
]

HISTORY = "horizons"
EXTENDING = "extending"


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def horizon_history(location: StoreLocation) -> list[dict[str, Any]]:
    """The store's horizons, oldest first (empty for a store made before they were kept)."""
    history = read_attributes(open_store(location)).get(HISTORY)
    return list(history) if isinstance(history, list) else []


def extension_under_way(location: StoreLocation) -> dict[str, float] | None:
    """{"from": s, "to": s} of an extension that started and did not finish, else None."""
    extending = read_attributes(open_store(location)).get(EXTENDING)
    return dict(extending) if isinstance(extending, dict) else None


def _update(location: StoreLocation, attributes: dict[str, Any]) -> None:
    # One write of the root zarr.json (a rename on disk, a single PUT on object storage) that
    # keeps the consolidated metadata stored with it.
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Consolidated metadata", category=UserWarning)
        import zarr

        group = zarr.open_group(open_store(location).zarr_root(), mode="r+")
    group.update_attributes(attributes)


def begin_extension(job: Job, from_t_max: float) -> None:
    """Point the store at `job` (the same map at a later t_max) and note the extension."""
    history = horizon_history(job_store(job))
    history.append({"t_max": job.flip.t_max, "from": from_t_max, "started": _now()})
    _update(
        job_store(job),
        {
            "config": job.saved_config(),
            "result_spec": job.result_spec(),
            "result_hash": job.result_hash(),
            HISTORY: history,
            EXTENDING: {"from": from_t_max, "to": job.flip.t_max},
        },
    )


def finish_extension(job: Job) -> None:
    """Note that every tile of the store now holds to the job's t_max."""
    history = horizon_history(job_store(job))
    if history and "finished" not in history[-1]:
        history[-1]["finished"] = _now()
    _update(job_store(job), {HISTORY: history, EXTENDING: None})


def tile_horizons(location: StoreLocation, plan: Sequence[Tile]) -> dict[Tile, float]:
    """The horizon (s) each tile of `plan` holds to; NaN where it was never computed.

    Every cell of a tile has its tile's horizon, so one cell per tile is read: the array at a
    stride of the tile shape.
    """
    import zarr

    array = zarr.open_array(open_store(location).zarr_root(read_only=True), path=HORIZON)
    rows, cols = array.chunks
    corners = np.asarray(array[::rows, ::cols])
    return {tile: float(corners[tile.row, tile.col]) for tile in plan}
