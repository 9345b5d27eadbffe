"""Small records a store keeps about itself in its root attributes: when it was last verified,
and when a job was handed to a cluster. They never change what the store's data mean.
"""

from __future__ import annotations

import warnings
from typing import Any

from pipeline.store.backend import StoreLocation, open_store
from pipeline.store.layout import read_attributes

__all__ = ["RECORDS", "read_record", "write_record"]

RECORDS = ("verified", "submitted")


def write_record(location: StoreLocation, name: str, record: dict[str, Any]) -> None:
    """Replace one record (a JSON-ready mapping) in the store's root attributes.

    One atomic write of the root zarr.json, which keeps its consolidated metadata.
    """
    if name not in RECORDS:
        raise ValueError(f"record: expected one of {RECORDS}, got {name!r}")
    import zarr

    store = open_store(location)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Consolidated metadata", category=UserWarning)
        group = zarr.open_group(store.zarr_root(), mode="r+")
    group.update_attributes({name: record})


def read_record(location: StoreLocation, name: str) -> dict[str, Any] | None:
    """One record of the store, or None when it has none (or it is not a mapping)."""
    record = read_attributes(open_store(location)).get(name)
    return record if isinstance(record, dict) else None
