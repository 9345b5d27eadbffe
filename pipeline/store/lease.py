"""The lease that lets one driver at a time write a store on object storage.

A lease object beside the store, created with If-None-Match and renewed every third of its
lifetime by compare-and-swap on its ETag (If-Match). Its expiry is judged on the object store's
own clock: the lease's Last-Modified against that of a probe object written just now, so two
hosts whose clocks disagree by minutes still agree on whether a lease is alive
(tests/test_object_faults.py runs a driver under faketime). A write whose answer was lost is
read back before it is repeated: the lease holds this driver's token if the write landed.
"""

from __future__ import annotations

import _thread
import json
import logging
import os
import socket
import threading
import time
import uuid
from collections.abc import Callable
from datetime import datetime, timedelta
from typing import Any

import obstore
from obstore.exceptions import AlreadyExistsError, BaseError, PreconditionError

from pipeline.store.retries import is_transient, one_line

__all__ = [
    "CLOCK_KEY",
    "LEASE_S",
    "LOCK_KEY",
    "LOCK_SUFFIX",
    "Renewal",
    "ServerClock",
    "lease_left_s",
    "lease_s",
    "read_lease",
    "server_now",
    "take_lease",
]

logger = logging.getLogger(__name__)

# The lease lives beside the store (URL + ".lock"), not in it: zarr lists a store's members and
# warns about foreign objects.
LOCK_SUFFIX = ".lock"
LOCK_KEY = "lease.json"
# A probe object beside the lease, written to read the object store's own clock.
CLOCK_KEY = "clock"
# A lease lives this long (s) unless its driver renews it (every third of it): a driver killed
# by SIGKILL holds the store for at most that. DPFRACTAL_LEASE_S sets another (tests use 3 s).
LEASE_S = 30.0


def lease_s() -> float:
    """The lease's lifetime in s: DPFRACTAL_LEASE_S, else LEASE_S."""
    return float(os.environ.get("DPFRACTAL_LEASE_S", LEASE_S))


# What a lease object holds: its owner's token, where it runs, and how long it lives without
# renewal (the holder's own setting, so a taker with another DPFRACTAL_LEASE_S judges it right).
def _lease(token: str, released: bool = False) -> bytes:
    holder: dict[str, Any] = {"owner": token, "host": socket.gethostname(), "pid": os.getpid()}
    holder["lease_s"] = 0.0 if released else lease_s()
    if released:
        holder["released"] = True
    holder["written"] = uuid.uuid4().hex[:8]  # every renewal a new ETag
    return json.dumps(holder).encode()


def read_lease(store: Any) -> tuple[str, dict[str, Any], datetime] | None:
    """(ETag, holder, Last-Modified on the store's clock) of the lease, or None if there is none.

    A torn or foreign object reads as a holder without an owner: expired.
    """
    try:
        current = obstore.get(store, LOCK_KEY)
        tag, written = current.meta["e_tag"], current.meta["last_modified"]
        raw = bytes(current.bytes())
    except FileNotFoundError:  # obstore raises it (or its NotFoundError) for a missing key
        return None
    try:
        holder = json.loads(raw)
    except ValueError:
        holder = {}
    if not isinstance(holder, dict) or not isinstance(holder.get("owner"), str):
        holder = {}
    return tag, holder, written


def server_now(store: Any) -> datetime:
    """The object store's own time: the Last-Modified of a probe object written just now."""
    obstore.put(store, CLOCK_KEY, b"")
    return obstore.head(store, CLOCK_KEY)["last_modified"]


class ServerClock:
    """The store's time for one wait on its lease: probed once (`server_now`), then carried
    on by this host's monotonic clock, so that a driver polling a live lease does not write
    the probe again on every poll.
    """

    def __init__(self, store: Any) -> None:
        self._store = store
        self._base: tuple[datetime, float] | None = None

    def __call__(self) -> datetime:
        if self._base is None:
            self._base = (server_now(self._store), time.monotonic())
        probed, at = self._base
        return probed + timedelta(seconds=time.monotonic() - at)


def lease_left_s(holder: dict[str, Any], written: datetime, now: datetime) -> float:
    """Seconds a lease written at `written` has left at `now` (both on the store's clock)."""
    if not holder or holder.get("released") is True:
        return -1.0  # torn, foreign or released: free now
    try:
        period = float(holder.get("lease_s", 0.0))
    except (TypeError, ValueError):
        period = 0.0
    # Last-Modified has whole seconds: a lease counts as live up to one second longer.
    return period + 1.0 - (now - written).total_seconds()


def _owned(store: Any, token: str) -> str | None:
    """The lease's ETag if this driver's token is in it (an ambiguous write that landed)."""
    current = read_lease(store)
    return current[0] if current is not None and current[1].get("owner") == token else None


def take_lease(
    store: Any, token: str, clock: Callable[[], datetime] | None = None
) -> tuple[str | None, dict[str, Any]]:
    """(the lease's ETag, {}) if this driver now holds it, else (None, the holder's lease with
    `left_s`, its seconds to live), judged on `clock` (default: a fresh `server_now`).

    A create or a swap whose answer was lost may have landed: the lease is read back, and
    holds this driver's token if it did (a retried create would otherwise be refused by the
    lease it wrote itself).
    """
    try:
        return obstore.put(store, LOCK_KEY, _lease(token), mode="create")["e_tag"], {}
    except AlreadyExistsError:
        pass
    except Exception as exc:
        if not is_transient(exc):
            raise
        if (tag := _owned(store, token)) is not None:
            return tag, {}
    current = read_lease(store)
    if current is None:
        return None, {}  # released just now: try again
    tag, holder, written = current
    if holder.get("owner") == token:
        return tag, {}
    left = lease_left_s(holder, written, clock() if clock is not None else server_now(store))
    if left > 0:
        return None, holder | {"left_s": left}
    try:
        return obstore.put(store, LOCK_KEY, _lease(token), mode={"e_tag": tag})["e_tag"], {}
    except (PreconditionError, AlreadyExistsError):
        pass  # another driver took the expired lease first, or our own swap landed
    except Exception as exc:
        if not is_transient(exc):
            raise
    tag = _owned(store, token)
    return (tag, {}) if tag is not None else (None, holder)


class Renewal(threading.Thread):
    """Renews a held lease every third of its lifetime by compare-and-swap.

    A lease lost (taken over, or not renewed for most of its lifetime) interrupts the driver,
    so that two drivers never write at once; stopping releases it by writing it expired, on its
    ETag, so that a lease another driver took meanwhile is never touched. A renewal whose answer
    was lost is read back: if the lease holds this driver's token, it is still ours.
    """

    def __init__(self, store: Any, token: str, tag: str) -> None:
        super().__init__(name="dpfractal-lease", daemon=True)
        self._store, self._token, self._tag = store, token, tag
        self._stopping = threading.Event()
        self._renewed = time.monotonic()

    def _swap(self, released: bool = False) -> str:
        lease = _lease(self._token, released)
        try:
            return obstore.put(self._store, LOCK_KEY, lease, mode={"e_tag": self._tag})["e_tag"]
        except PreconditionError:
            tag = _owned(self._store, self._token)  # our own earlier swap may have landed
            if tag is None:
                raise
            return obstore.put(self._store, LOCK_KEY, lease, mode={"e_tag": tag})["e_tag"]

    def run(self) -> None:
        while not self._stopping.wait(lease_s() / 3):
            try:
                self._tag = self._swap()
                self._renewed = time.monotonic()
                continue
            except PreconditionError:
                logger.error("the store's lease was taken over by another driver; stopping")
            except (BaseError, OSError) as exc:  # a passing network error: try at the next turn
                if time.monotonic() - self._renewed < 0.8 * lease_s():
                    logger.warning("could not renew the store's lease (%s)", one_line(exc))
                    continue
                logger.error("the store's lease could not be renewed in time; stopping")
            if not self._stopping.is_set():
                _thread.interrupt_main()  # the driver stops, keeping its finished tiles
            return

    def stop(self) -> None:
        self._stopping.set()
        self.join()
        try:
            self._swap(released=True)
        except (BaseError, OSError):
            pass  # taken over, gone or unreachable: it expires by itself
