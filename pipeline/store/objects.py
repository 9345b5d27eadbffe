"""A store on object storage (S3, GCS, Azure) through obstore, and its lease lock.

Why obstore (zarr's `ObjectStore`) and not fsspec/s3fs: its writes are single PUTs (atomic per
object, so one tile's chunk of one array is never half there), it has real conditional writes
(`If-None-Match` to create, `If-Match` on the ETag to replace) that make a lock possible, and
its listings are never cached (s3fs's `ls` goes stale after another process writes: s3fs #903),
which `status` and resume depend on. Notebooks still open the store with
`xarray.open_zarr("s3://…", storage_options=…)` (fsspec): a reader needs none of that.
"""

from __future__ import annotations

import contextlib
import functools
import logging
import os
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timedelta
from typing import Any, TypeVar

import obstore
from obstore.exceptions import BaseError
from zarr.abc.store import Store
from zarr.core.buffer import Buffer

from pipeline.locations import redact
from pipeline.store.errors import StoreError, StoreLocked
from pipeline.store.lease import (
    LOCK_SUFFIX,
    Renewal,
    ServerClock,
    lease_left_s,
    read_lease,
    server_now,
    take_lease,
)
from pipeline.store.object_zarr import RetryingObjectStore
from pipeline.store.retries import (
    RETRY_KEYS,
    RetryPolicy,
    StoreUnavailable,
    one_line,
    retry,
)

__all__ = ["ObjectBackend"]

logger = logging.getLogger(__name__)

Outcome = TypeVar("Outcome")

# obstore's options that configure its HTTP client rather than the store itself.
_CLIENT_KEYS = {
    "allow_http",
    "allow_invalid_certificates",
    "connect_timeout",
    "timeout",
    "pool_idle_timeout",
    "proxy_url",
    "user_agent",
}
# Bounded waits: a request that gets no answer (a write whose reply was lost) fails after 10 s
# and is sent again (retries.py), well before a 60 s hang; an unreachable endpoint is an error
# within the retry budget. A chunk is a few hundred kB at most, so 10 s is generous.
_CLIENT_DEFAULTS = {"connect_timeout": timedelta(seconds=5), "timeout": timedelta(seconds=10)}


def _text(value: Any) -> Any:
    return value if isinstance(value, bool | str) else str(value)


@dataclass(frozen=True)
class ObjectBackend:
    """One job's store under an object-store URL; `options` are obstore's config keys."""

    url: str
    options: tuple[tuple[str, Any], ...] = field(default=(), repr=False)

    @property
    def location(self) -> str:
        return self.url

    @functools.cached_property
    def policy(self) -> RetryPolicy:
        """How requests that fail in passing are repeated (store_options: max_retries, ...)."""
        try:
            return RetryPolicy.from_options(dict(self.options))
        except (TypeError, ValueError) as exc:
            raise StoreError(f"{self.url}: {exc}") from None

    def _store(self, url: str | None = None) -> Any:
        options = {k: v for k, v in self.options if k not in RETRY_KEYS}
        client = _CLIENT_DEFAULTS | {k: _text(v) for k, v in options.items() if k in _CLIENT_KEYS}
        # Client options given here replace obstore's own reading of the environment, so the
        # one that S3 emulators need (plain HTTP) is read from it as obstore would.
        if "allow_http" not in client and os.environ.get("AWS_ALLOW_HTTP", "").lower() == "true":
            client["allow_http"] = True
        # obstore takes strings (and booleans) for its keys: `timeout: 30` means "30" seconds.
        config = {k: _text(v) for k, v in options.items() if k not in _CLIENT_KEYS}
        retry_config = self.policy.obstore_config()
        try:
            return obstore.store.from_url(
                url or self.url,
                config=config or None,
                client_options=client,
                retry_config=retry_config,
            )
        except (BaseError, OSError, ValueError, TypeError) as exc:
            raise StoreError(
                f"{self.url}: cannot use the store options ({self.explain(exc)})"
            ) from None

    def explain(self, exc: BaseException) -> str:
        """An obstore error as one line, credentials removed: the service's own code and message
        when it sent one (`NoSuchBucket: The specified bucket does not exist`).
        """
        return redact(one_line(exc), dict(self.options))[:300]

    def _retried(self, operation: str, call: Callable[[], Outcome]) -> Outcome:
        """`call()` retried by the policy; a failure that is an answer becomes a StoreError."""
        try:
            return retry(self.policy, self.url, operation, call)
        except StoreUnavailable as exc:
            raise StoreUnavailable(redact(str(exc), dict(self.options))) from None
        except (BaseError, OSError) as exc:  # obstore raises OSErrors too (missing, denied)
            raise StoreError(f"{self.url}: cannot {operation} ({self.explain(exc)})") from None

    def zarr_root(self, read_only: bool = False) -> Store:
        return RetryingObjectStore(
            self._store(), read_only=read_only, policy=self.policy, location=self.url
        )

    def read(self, key: str) -> bytes | None:
        store = self._store()

        def get() -> bytes | None:
            try:
                return bytes(obstore.get(store, key).bytes())
            except FileNotFoundError:  # obstore raises it (or NotFoundError) for a missing key
                return None

        return self._retried(f"read {key}", get)

    def read_many(self, keys: Sequence[str]) -> list[bytes | None]:
        # Through zarr's store, whose requests are retried (object_zarr.py), all at once: on a
        # store tens of milliseconds away, one after the other would cost a tile each time.
        import asyncio

        from zarr.core.buffer import default_buffer_prototype
        from zarr.core.sync import sync

        root, prototype = self.zarr_root(read_only=True), default_buffer_prototype()

        async def get_all() -> list[Buffer | None]:
            return await asyncio.gather(*(root.get(key, prototype) for key in keys))

        return [None if raw is None else raw.to_bytes() for raw in sync(get_all())]

    def put_many(self, objects: Sequence[tuple[str, Buffer | None]]) -> None:
        # One PUT (or DELETE) an object, atomic on every object store, retried; all at once.
        import asyncio

        from zarr.core.sync import sync

        root = self.zarr_root()

        async def put(key: str, data: Buffer | None) -> None:
            await (root.delete(key) if data is None else root.set(key, data))

        async def put_all() -> None:
            await asyncio.gather(*(put(key, data) for key, data in objects))

        sync(put_all())

    def _listing(self, prefix: str | None = None) -> list[dict[str, Any]]:
        """The metadata of every object under `prefix` (all, for None): one paged listing,
        listed again from the start if a page fails."""
        where = None if prefix is None else prefix.rstrip("/") + "/"
        store = self._store()

        def listing() -> list[dict[str, Any]]:
            pages = obstore.list(store, prefix=where, chunk_size=1000)
            return [meta for page in pages for meta in page]

        return self._retried("list " + ("the store" if prefix is None else prefix), listing)

    def keys(self, prefix: str) -> list[str]:
        """Every object key under `prefix` (one listing, paged by the service)."""
        return [meta["path"] for meta in self._listing(prefix)]

    def exists(self) -> bool:
        store = self._store()
        page = self._retried(
            "reach the store", lambda: next(iter(obstore.list(store, chunk_size=1)), [])
        )
        return bool(page)

    def check_location(self) -> None:
        self.exists()  # reaches the bucket: a missing bucket or bad credentials fail here

    def entries(self) -> list[str]:
        store = self._store()
        listing = self._retried("list the store", lambda: obstore.list_with_delimiter(store))
        names = [prefix.rstrip("/") for prefix in listing["common_prefixes"]]
        names += [meta["path"] for meta in listing["objects"]]
        return sorted(names)

    def clear(self) -> None:
        store = self._store()
        keys = [meta["path"] for meta in self._listing()]
        for start in range(0, len(keys), 1000):
            batch = keys[start : start + 1000]
            self._retried(f"delete {batch[0]}", lambda batch=batch: obstore.delete(store, batch))

    def newest_write(self, prefix: str) -> datetime | None:
        times = [meta["last_modified"] for meta in self._listing(prefix)]
        return max(times).astimezone() if times else None

    @contextlib.contextmanager
    def lock(self, wait_s: float) -> Iterator[None]:
        """A lease object, created with If-None-Match and renewed on its ETag (If-Match).

        Exactly one driver creates it; an expired lease (its driver died) is taken over by
        compare-and-swap, so two drivers racing for it cannot both win. Expiry is judged on
        the object store's clock (the lease's Last-Modified against a probe written now), never
        by comparing this host's clock with the holder's.
        """
        store = self._lock_store()
        token = uuid.uuid4().hex
        deadline = time.monotonic() + wait_s
        clock = ServerClock(store)  # the store's time, probed once for this whole wait
        while True:
            # A refusal (AccessDenied: a read-only bucket) is a StoreError naming the lock.
            take = functools.partial(take_lease, store, token, clock)
            tag, holder = self._retried("take the store's lock", take)
            if tag is not None:
                break
            if time.monotonic() >= deadline:
                left = max(0.0, float(holder.get("left_s", 0.0)))
                expires = datetime.now().astimezone() + timedelta(seconds=left)
                who = f"{holder.get('host', '?')}, pid {holder.get('pid', '?')}"
                raise StoreLocked(
                    f"{self.url} is in use by another dpfractal driver ({who}); its lease "
                    f"expires at {expires:%H:%M:%S} unless renewed: wait for it to finish "
                    "(`dpfractal status` follows it) or stop it"
                )
            time.sleep(min(0.5, max(0.0, deadline - time.monotonic())))
        renewal = Renewal(store, token, tag)
        renewal.start()
        try:
            yield
        finally:
            renewal.stop()

    def _lock_store(self) -> Any:
        return self._store(self.url + LOCK_SUFFIX)

    def locked(self) -> bool:
        """Whether a live (unexpired) lease is on the store, without taking it."""
        store = self._lock_store()
        try:
            current = self._retried("read the store's lock", lambda: read_lease(store))
        except StoreError:
            return True  # unreadable: assume a driver, rather than two
        if current is None:
            return False
        _, holder, written = current
        try:
            now = self._retried("read the store's clock", lambda: server_now(store))
        except StoreError:
            return True
        return lease_left_s(holder, written, now) > 0
