"""A store on object storage (S3, GCS, Azure) through obstore, and its lease lock.

Why obstore (zarr's `ObjectStore`) and not fsspec/s3fs: its writes are single PUTs (atomic per
object, so one tile's chunk of one array is never half there), it has real conditional writes
(`If-None-Match` to create, `If-Match` on the ETag to replace) that make a lock possible, and
its listings are never cached (s3fs's `ls` goes stale after another process writes: s3fs #903),
which `status` and resume depend on. Notebooks still open the store with
`xarray.open_zarr("s3://…", storage_options=…)` (fsspec): a reader needs none of that.
"""

from __future__ import annotations

import _thread
import contextlib
import json
import logging
import os
import re
import socket
import threading
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass, field
from datetime import datetime, timedelta
from typing import Any

import obstore
from obstore.exceptions import AlreadyExistsError, BaseError, PreconditionError
from zarr.abc.store import Store
from zarr.storage import ObjectStore

from pipeline.locations import redact
from pipeline.store.errors import StoreError, StoreLocked

__all__ = ["LEASE_S", "LOCK_KEY", "LOCK_SUFFIX", "ObjectBackend"]

logger = logging.getLogger(__name__)

# The lease lives beside the store (URL + ".lock"), not in it: zarr lists a store's members and
# warns about foreign objects.
LOCK_SUFFIX = ".lock"
LOCK_KEY = "lease.json"
# A lease lives this long (s) unless its driver renews it (every third of it): a driver killed
# by SIGKILL holds the store for at most that. DPFRACTAL_LEASE_S sets another (tests use 3 s).
LEASE_S = 30.0


def lease_s() -> float:
    """The lease's lifetime in s: DPFRACTAL_LEASE_S, else LEASE_S."""
    return float(os.environ.get("DPFRACTAL_LEASE_S", LEASE_S))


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
# Bounded waits: an unreachable endpoint is an error within about half a minute, not a hang.
_CLIENT_DEFAULTS = {"connect_timeout": timedelta(seconds=5), "timeout": timedelta(seconds=60)}
_RETRIES = {"max_retries": 3, "retry_timeout": timedelta(seconds=20)}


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

    def _store(self, url: str | None = None) -> Any:
        options = dict(self.options)
        client = _CLIENT_DEFAULTS | {k: _text(v) for k, v in options.items() if k in _CLIENT_KEYS}
        # Client options given here replace obstore's own reading of the environment, so the
        # one that S3 emulators need (plain HTTP) is read from it as obstore would.
        if "allow_http" not in client and os.environ.get("AWS_ALLOW_HTTP", "").lower() == "true":
            client["allow_http"] = True
        # obstore takes strings (and booleans) for its keys: `timeout: 30` means "30" seconds.
        config = {k: _text(v) for k, v in options.items() if k not in _CLIENT_KEYS}
        try:
            return obstore.store.from_url(
                url or self.url, config=config or None, client_options=client, retry_config=_RETRIES
            )
        except (BaseError, OSError, ValueError, TypeError) as exc:
            raise StoreError(
                f"{self.url}: cannot use the store options ({self.explain(exc)})"
            ) from None

    def explain(self, exc: BaseException) -> str:
        """An obstore error as one line, credentials removed: the service's own code and message
        when it sent one (`NoSuchBucket: The specified bucket does not exist`).
        """
        text = " ".join(str(exc).split())
        code, message = (
            re.search(r"<Code>(.*?)</Code>", text),
            re.search(r"<Message>(.*?)</Message>", text),
        )
        if code:
            text = code.group(1) + (f": {message.group(1)}" if message else "")
        elif "error sending request" in text or "Connection refused" in text:
            text = "the endpoint does not answer (" + text.split(" - ")[-1][:120] + ")"
        return redact(text, dict(self.options))[:300]

    def zarr_root(self, read_only: bool = False) -> Store:
        return ObjectStore(self._store(), read_only=read_only)

    def read(self, key: str) -> bytes | None:
        try:
            return bytes(obstore.get(self._store(), key).bytes())
        except FileNotFoundError:  # obstore raises it (or its NotFoundError) for a missing key
            return None
        except (BaseError, OSError) as exc:  # obstore raises OSErrors too (missing, denied)
            raise StoreError(f"{self.url}: cannot read {key} ({self.explain(exc)})") from None

    def _listing(self, prefix: str | None = None) -> list[dict[str, Any]]:
        """The metadata of every object under `prefix` (all, for None): one paged listing."""
        where = None if prefix is None else prefix.rstrip("/") + "/"
        try:
            pages = obstore.list(self._store(), prefix=where, chunk_size=1000)
            return [meta for page in pages for meta in page]
        except (BaseError, OSError) as exc:  # obstore raises OSErrors too (missing, denied)
            what = "the store" if prefix is None else prefix
            raise StoreError(f"{self.url}: cannot list {what} ({self.explain(exc)})") from None

    def keys(self, prefix: str) -> list[str]:
        """Every object key under `prefix` (one listing, paged by the service)."""
        return [meta["path"] for meta in self._listing(prefix)]

    def exists(self) -> bool:
        try:
            page = next(iter(obstore.list(self._store(), chunk_size=1)), [])
        except (BaseError, OSError) as exc:  # obstore raises OSErrors too (missing, denied)
            raise StoreError(f"{self.url}: cannot reach the store ({self.explain(exc)})") from None
        return bool(page)

    def check_location(self) -> None:
        self.exists()  # reaches the bucket: a missing bucket or bad credentials fail here

    def entries(self) -> list[str]:
        try:
            listing = obstore.list_with_delimiter(self._store())
        except (BaseError, OSError) as exc:  # obstore raises OSErrors too (missing, denied)
            raise StoreError(f"{self.url}: cannot list the store ({self.explain(exc)})") from None
        names = [prefix.rstrip("/") for prefix in listing["common_prefixes"]]
        names += [meta["path"] for meta in listing["objects"]]
        return sorted(names)

    def clear(self) -> None:
        store = self._store()
        keys = [meta["path"] for meta in self._listing()]
        for start in range(0, len(keys), 1000):
            obstore.delete(store, keys[start : start + 1000])

    def newest_write(self, prefix: str) -> datetime | None:
        times = [meta["last_modified"] for meta in self._listing(prefix)]
        return max(times).astimezone() if times else None

    @contextlib.contextmanager
    def lock(self, wait_s: float) -> Iterator[None]:
        """A lease object, created with If-None-Match and renewed on its ETag (If-Match).

        Exactly one driver creates it; an expired lease (its driver died) is taken over by
        compare-and-swap, so two drivers racing for it cannot both win.
        """
        store = self._lock_store()
        token = uuid.uuid4().hex
        deadline = time.monotonic() + wait_s
        while True:
            try:
                tag, holder = _take(store, token)
            except (BaseError, OSError) as exc:  # e.g. AccessDenied: a read-only bucket
                why = self.explain(exc)
                raise StoreError(f"{self.url}: cannot take the store's lock ({why})") from None
            if tag is not None:
                break
            if time.monotonic() >= deadline:
                expires = datetime.fromtimestamp(holder.get("expires", 0)).astimezone()
                who = f"{holder.get('host', '?')}, pid {holder.get('pid', '?')}"
                raise StoreLocked(
                    f"{self.url} is in use by another dpfractal driver ({who}); its lease "
                    f"expires at {expires:%H:%M:%S} unless renewed: wait for it to finish "
                    "(`dpfractal status` follows it) or stop it"
                )
            time.sleep(min(0.5, max(0.0, deadline - time.monotonic())))
        renewal = _Renewal(store, token, tag)
        renewal.start()
        try:
            yield
        finally:
            renewal.stop()

    def _lock_store(self) -> Any:
        return self._store(self.url + LOCK_SUFFIX)

    def locked(self) -> bool:
        """Whether a live (unexpired) lease is on the store, without taking it."""
        try:
            holder = json.loads(bytes(obstore.get(self._lock_store(), LOCK_KEY).bytes()))
        except FileNotFoundError:  # obstore raises it (or its NotFoundError) for a missing key
            return False
        except (BaseError, OSError, ValueError):
            return True  # unreadable: assume a driver, rather than two
        return isinstance(holder, dict) and float(holder.get("expires", 0) or 0) > time.time()


def _lease(token: str, expires: float | None = None) -> bytes:
    holder = {"owner": token, "host": socket.gethostname(), "pid": os.getpid()}
    holder["expires"] = time.time() + lease_s() if expires is None else expires
    return json.dumps(holder).encode()


def _take(store: Any, token: str) -> tuple[str | None, dict[str, Any]]:
    """(the lease's ETag, {}) if this driver now holds it, else (None, the holder's lease)."""
    try:
        return obstore.put(store, LOCK_KEY, _lease(token), mode="create")["e_tag"], {}
    except AlreadyExistsError:
        pass
    try:
        current = obstore.get(store, LOCK_KEY)
        tag = current.meta["e_tag"]  # first: a torn lease is still replaced on its ETag
        raw = bytes(current.bytes())
    except FileNotFoundError:  # obstore raises it (or its NotFoundError) for a missing key
        return None, {}  # released just now: try again
    try:
        holder = json.loads(raw)
    except ValueError:
        holder = {}
    if not isinstance(holder, dict):
        holder = {}  # a torn or foreign lease object: expired, so taken over
    try:
        expires = float(holder.get("expires", 0))
    except (TypeError, ValueError):
        expires = 0.0
    if expires > time.time():
        return None, holder
    try:
        return obstore.put(store, LOCK_KEY, _lease(token), mode={"e_tag": tag})["e_tag"], {}
    except (PreconditionError, AlreadyExistsError):
        return None, holder  # another driver took the expired lease first


class _Renewal(threading.Thread):
    """Renews a held lease every third of its lifetime by compare-and-swap.

    A lease lost (taken over, or not renewed for most of its lifetime) interrupts the driver,
    so that two drivers never write at once; stopping releases it by writing it expired, on its
    ETag, so that a lease another driver took meanwhile is never touched.
    """

    def __init__(self, store: Any, token: str, tag: str) -> None:
        super().__init__(name="dpfractal-lease", daemon=True)
        self._store, self._token, self._tag = store, token, tag
        self._stopping = threading.Event()
        self._renewed = time.monotonic()

    def run(self) -> None:
        while not self._stopping.wait(lease_s() / 3):
            try:
                self._tag = obstore.put(
                    self._store, LOCK_KEY, _lease(self._token), mode={"e_tag": self._tag}
                )["e_tag"]
                self._renewed = time.monotonic()
                continue
            except PreconditionError:
                logger.error("the store's lease was taken over by another driver; stopping")
            except (BaseError, OSError) as exc:  # a passing network error: try at the next turn
                if time.monotonic() - self._renewed < 0.8 * lease_s():
                    logger.warning("could not renew the store's lease (%s)", type(exc).__name__)
                    continue
                logger.error("the store's lease could not be renewed in time; stopping")
            if not self._stopping.is_set():
                _thread.interrupt_main()  # the driver stops, keeping its finished tiles
            return

    def stop(self) -> None:
        self._stopping.set()
        self.join()
        try:
            obstore.put(self._store, LOCK_KEY, _lease(self._token, 0.0), mode={"e_tag": self._tag})
        except (BaseError, OSError):
            pass  # taken over, gone or unreachable: it expires by itself
