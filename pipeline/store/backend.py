"""Where a store lives: the `StoreBackend` protocol and the local-folder backend.

Everything the pipeline does to a store beyond zarr's own reads and writes goes through a
backend: its zarr root, raw metadata reads, listing and clearing its top level, when a prefix
was last written (for `status` and the pyramid), and the one-driver lock. A new kind of storage
(object stores) is a new backend; no module of the store joins paths but this one.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import shutil
import time
import uuid
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any, Protocol, runtime_checkable

from pipeline.config import Job
from pipeline.locations import parse_location
from pipeline.store.errors import StoreError, StoreLocked

if TYPE_CHECKING:
    from zarr.abc.store import Store
    from zarr.core.buffer import Buffer

__all__ = [
    "LocalBackend",
    "StoreBackend",
    "StoreLocation",
    "flock_within",
    "job_store",
    "open_store",
]

_LOCK_POLL_S = 0.02


def flock_within(fd: int | IO[str], wait_s: float, poll_s: float = _LOCK_POLL_S) -> bool:
    """Take an exclusive flock on the open file `fd`, trying every `poll_s` until `wait_s` (s)
    have passed: whether it was taken. Serves the store's driver lock and the machine's compile
    lock (pipeline/compute/warmup.py); each says in its own way what a lock not taken means.
    """
    deadline = time.monotonic() + wait_s
    while True:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return True
        except BlockingIOError:
            if time.monotonic() >= deadline:
                return False
            time.sleep(poll_s)


@runtime_checkable
class StoreBackend(Protocol):
    """One job's store on some storage; picklable, so tasks carry it to workers."""

    @property
    def location(self) -> str:
        """How messages name the store (an absolute path, or a URL)."""
        ...

    def zarr_root(self, read_only: bool = False) -> Store:
        """The zarr store at the root of the job's store."""
        ...

    def read(self, key: str) -> bytes | None:
        """The bytes of one object (e.g. "zarr.json"), or None when there is none."""
        ...

    def read_many(self, keys: Sequence[str]) -> list[bytes | None]:
        """The bytes of each object (None where there is none), at once where storage allows."""
        ...

    def put_many(self, objects: Sequence[tuple[str, Buffer | None]]) -> None:
        """Write each object whole (a reader sees its old bytes or its new, never part of them),
        or delete it where the bytes are None: at once where the storage allows."""
        ...

    def exists(self) -> bool:
        """Whether anything is at the location (an empty folder counts)."""
        ...

    def check_location(self) -> None:
        """StoreError if the location cannot hold a store (a file where a folder belongs)."""
        ...

    def entries(self) -> list[str]:
        """Names at the top level of the store."""
        ...

    def keys(self, prefix: str) -> list[str]:
        """Every object key under a prefix (e.g. "status/c"), from one listing."""
        ...

    def clear(self) -> None:
        """Remove everything in the store, keeping the store itself (and its lock)."""
        ...

    def newest_write(self, prefix: str) -> datetime | None:
        """When an object under `prefix` was last written (local time), None if none is."""
        ...

    def lock(self, wait_s: float) -> contextlib.AbstractContextManager[None]:
        """Hold the store's one-driver lock, waiting up to `wait_s` (s); else StoreLocked."""
        ...

    def locked(self) -> bool:
        """Whether a driver holds the lock now."""
        ...


@dataclass(frozen=True)
class LocalBackend:
    """A store in a local folder (or one every worker mounts at the same path)."""

    path: Path

    @property
    def location(self) -> str:
        return str(self.path)

    def zarr_root(self, read_only: bool = False) -> Store:
        from zarr.storage import LocalStore

        return LocalStore(self.path, read_only=read_only)

    def read(self, key: str) -> bytes | None:
        file = self.path / key
        return file.read_bytes() if file.is_file() else None

    def read_many(self, keys: Sequence[str]) -> list[bytes | None]:
        return [self.read(key) for key in keys]

    def put_many(self, objects: Sequence[tuple[str, Buffer | None]]) -> None:
        # On the calling thread, one file after the other: a tile's file takes tens of
        # microseconds, less than handing it to a thread as zarr's LocalStore does (issue 21).
        for key, data in objects:
            path = self.path / key
            if data is None:
                path.unlink(missing_ok=True)
            else:
                _replace_file(path, data.as_buffer_like())

    def exists(self) -> bool:
        return self.path.exists()

    def check_location(self) -> None:
        if self.path.exists() and not self.path.is_dir():
            raise StoreError(f"{self.path} is a file, not a store folder")

    def entries(self) -> list[str]:
        return sorted(entry.name for entry in self.path.iterdir())

    def keys(self, prefix: str) -> list[str]:
        keys = []
        for folder, _, files in os.walk(self.path / prefix):
            relative = Path(folder).relative_to(self.path).as_posix()
            # Leftovers of a killed writer are not objects.
            keys += [f"{relative}/{name}" for name in files if not name.endswith(".partial")]
        return keys

    def clear(self) -> None:
        # The folder itself stays: the driver's flock is on it.
        for entry in self.path.iterdir():
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            else:
                entry.unlink()

    def newest_write(self, prefix: str) -> datetime | None:
        times = [os.stat(self.path / key).st_mtime for key in self.keys(prefix)]
        return datetime.fromtimestamp(max(times)).astimezone() if times else None

    @contextlib.contextmanager
    def lock(self, wait_s: float) -> Iterator[None]:
        """flock on the store folder itself (created if missing).

        Nothing extra lands in the store (zarr warns about foreign files), and the kernel drops
        the lock when the driver dies, even by SIGKILL.
        """
        self.check_location()
        self.path.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDONLY)
        try:
            if not flock_within(fd, wait_s):
                raise StoreLocked(
                    f"{self.path} is in use by another dpfractal driver; wait for it to "
                    "finish (`dpfractal status` follows it) or stop it first"
                )
            yield
        finally:
            os.close(fd)

    def locked(self) -> bool:
        # Takes the flock for an instant if it is free.
        try:
            with self.lock(wait_s=0):
                return False
        except StoreLocked:
            return True


def _replace_file(path: Path, data: memoryview | bytes) -> None:
    # As zarr's LocalStore writes: to a file beside the target, then renamed over it, so a
    # killed writer leaves the old bytes or the new (and a `.partial` file no listing counts).
    partial = path.with_suffix(f".{uuid.uuid4().hex}.partial")
    try:
        try:
            file = partial.open("wb")
        except FileNotFoundError:  # the tile row's first chunk: its folder is new
            path.parent.mkdir(parents=True, exist_ok=True)
            file = partial.open("wb")
        with file:
            file.write(data)
        partial.replace(path)
    except BaseException:
        partial.unlink(missing_ok=True)
        raise


StoreLocation = StoreBackend | str | Path


def open_store(location: StoreLocation, options: Mapping[str, Any] | None = None) -> StoreBackend:
    """The backend for a location: a backend as it is, a local path (made absolute), or an
    object-store URL reached with `options` (and the service's environment variables).
    """
    if isinstance(location, StoreBackend):
        return location
    try:
        parsed = parse_location(location)
    except ValueError as exc:
        raise StoreError(str(exc)) from None
    if isinstance(parsed, Path):
        return LocalBackend(parsed)
    from pipeline.store.objects import ObjectBackend  # obstore only where it is used

    return ObjectBackend(parsed, tuple(sorted((options or {}).items())))


def job_store(job: Job) -> StoreBackend:
    """The backend of a job's store, with the job's store_options."""
    return open_store(job.store, job.store_options)
