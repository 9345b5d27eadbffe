"""One job's zarr store: where it lives (a `StoreBackend`), its layout, creating or resuming it
for a job, and tile IO. Every function takes a backend or a location (a local path today).
"""

from pipeline.store.backend import LocalBackend, StoreBackend, StoreLocation, open_store
from pipeline.store.errors import StoreError, StoreLocked, StoreMismatch
from pipeline.store.layout import create_store, creation_steps, store_arrays
from pipeline.store.prepare import (
    LOCK_WAIT_S,
    is_locked,
    lock_store,
    prepare_store,
    saved_job,
    store_differences,
)
from pipeline.store.tiles import done_tiles, last_advanced, write_tile

__all__ = [
    "LOCK_WAIT_S",
    "LocalBackend",
    "StoreBackend",
    "StoreError",
    "StoreLocation",
    "StoreLocked",
    "StoreMismatch",
    "create_store",
    "creation_steps",
    "done_tiles",
    "is_locked",
    "last_advanced",
    "lock_store",
    "open_store",
    "prepare_store",
    "saved_job",
    "store_arrays",
    "store_differences",
    "write_tile",
]
