"""Why a store cannot be used."""

from __future__ import annotations

from collections.abc import Sequence

from pipeline.errors import UserError

__all__ = ["StoreError", "StoreLocked", "StoreMismatch"]


class StoreError(UserError):
    """A store that cannot be used for this job; the message says why."""


class StoreMismatch(StoreError):
    """The store was made by a job with other result-determining settings."""

    def __init__(self, location: str, differences: Sequence[str]) -> None:
        self.differences = list(differences)
        listing = "\n".join(f"  {line}" for line in self.differences)
        super().__init__(
            f"{location} holds a different job; these settings differ:\n{listing}\n"
            "Use another store path, or delete the store to start over."
        )


class StoreLocked(StoreError):
    """Another driver holds the store."""
