"""One job's zarr store: where it lives (a `StoreBackend`: a local folder, or object storage
through obstore), its layout, creating or resuming it for a job, and tile IO. Every function
takes a backend or a location; `job_store(job)` is a job's, with its store_options.
"""

from pipeline.store.backend import (
    LocalBackend,
    StoreBackend,
    StoreLocation,
    job_store,
    open_store,
)
from pipeline.store.errors import StoreError, StoreLocked, StoreMismatch, damaged_reads
from pipeline.store.layout import create_store, creation_steps, store_arrays
from pipeline.store.prepare import (
    LOCK_WAIT_S,
    check_store,
    is_locked,
    lock_store,
    prepare_store,
    saved_job,
    store_differences,
)
from pipeline.store.records import read_record, write_record
from pipeline.store.retries import StoreUnavailable
from pipeline.store.tiles import (
    clear_tiles,
    done_tiles,
    last_advanced,
    mirror_values,
    read_tile,
    write_tile,
)

__all__ = [
    "StoreUnavailable",
    "LOCK_WAIT_S",
    "LocalBackend",
    "StoreBackend",
    "StoreError",
    "StoreLocation",
    "StoreLocked",
    "StoreMismatch",
    "check_store",
    "clear_tiles",
    "create_store",
    "damaged_reads",
    "creation_steps",
    "done_tiles",
    "is_locked",
    "job_store",
    "last_advanced",
    "lock_store",
    "open_store",
    "prepare_store",
    "read_record",
    "mirror_values",
    "read_tile",
    "saved_job",
    "store_arrays",
    "store_differences",
    "write_record",
    "write_tile",
]
