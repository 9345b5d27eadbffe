"""zarr's obstore adapter with every request retried by the store's `RetryPolicy`.

zarr reads and writes a map's chunks through `zarr.storage.ObjectStore`; this subclass sends
each of its requests through `retries.retry_async`, so a chunk whose body was cut off, or whose
write was never answered, is fetched or written again rather than failing its tile. Every such
request is safe to repeat: a chunk PUT replaces the object with the same bytes, and zarr's
create-if-absent (`set_if_not_exists`) treats an object already there as done.
"""

from __future__ import annotations

from collections.abc import AsyncGenerator, Callable, Iterable
from typing import Any

from zarr.abc.store import ByteRequest
from zarr.core.buffer import Buffer, BufferPrototype
from zarr.storage import ObjectStore

from pipeline.store.retries import RetryPolicy, retry_async

__all__ = ["RetryingObjectStore"]


class RetryingObjectStore(ObjectStore):
    """An `ObjectStore` whose requests are retried; `location` names the store in errors."""

    def __init__(
        self, store: Any, *, read_only: bool = False, policy: RetryPolicy, location: str
    ) -> None:
        super().__init__(store, read_only=read_only)
        self.policy = policy
        self.location = location

    def with_read_only(self, read_only: bool = False) -> RetryingObjectStore:
        return type(self)(
            self.store, read_only=read_only, policy=self.policy, location=self.location
        )

    def __getstate__(self) -> dict[Any, Any]:
        return super().__getstate__() | {"policy": self.policy, "location": self.location}

    def __setstate__(self, state: dict[Any, Any]) -> None:
        self.policy = state.pop("policy")
        self.location = state.pop("location")
        super().__setstate__(state)

    async def get(
        self, key: str, prototype: BufferPrototype, byte_range: ByteRequest | None = None
    ) -> Buffer | None:
        read = super().get
        return await retry_async(
            self.policy, self.location, f"read {key}", lambda: read(key, prototype, byte_range)
        )

    async def get_partial_values(
        self, prototype: BufferPrototype, key_ranges: Iterable[tuple[str, ByteRequest | None]]
    ) -> list[Buffer | None]:
        ranges = list(key_ranges)
        read = super().get_partial_values
        what = f"read {ranges[0][0]}" + (f" and {len(ranges) - 1} more" if len(ranges) > 1 else "")
        return await retry_async(self.policy, self.location, what, lambda: read(prototype, ranges))

    async def exists(self, key: str) -> bool:
        ask = super().exists
        return await retry_async(self.policy, self.location, f"look up {key}", lambda: ask(key))

    async def getsize(self, key: str) -> int:
        ask = super().getsize
        return await retry_async(self.policy, self.location, f"look up {key}", lambda: ask(key))

    async def set(self, key: str, value: Buffer) -> None:
        write = super().set
        await retry_async(self.policy, self.location, f"write {key}", lambda: write(key, value))

    async def set_if_not_exists(self, key: str, value: Buffer) -> None:
        write = super().set_if_not_exists
        await retry_async(self.policy, self.location, f"create {key}", lambda: write(key, value))

    async def delete(self, key: str) -> None:
        remove = super().delete
        await retry_async(self.policy, self.location, f"delete {key}", lambda: remove(key))

    async def _listed(self, what: str, keys: Callable[[], AsyncGenerator[str, None]]) -> list[str]:
        """One whole listing, retried as a whole: a page cut off mid-body lists again."""
        return await retry_async(self.policy, self.location, what, lambda: _collect(keys()))

    async def list(self) -> AsyncGenerator[str, None]:  # type: ignore[override]
        for key in await self._listed("list the store", super().list):
            yield key

    async def list_prefix(self, prefix: str) -> AsyncGenerator[str, None]:  # type: ignore[override]
        every = super().list_prefix
        for key in await self._listed(f"list {prefix}", lambda: every(prefix)):
            yield key

    async def list_dir(self, prefix: str) -> AsyncGenerator[str, None]:  # type: ignore[override]
        members = super().list_dir
        for key in await self._listed(f"list {prefix or 'the store'}", lambda: members(prefix)):
            yield key


async def _collect(keys: AsyncGenerator[str, None]) -> list[str]:
    return [key async for key in keys]
