"""Why a store cannot be used."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Sequence
from types import TracebackType

from pipeline.errors import StoreDamaged, UserError

__all__ = ["StoreError", "StoreLocked", "StoreMismatch", "damaged_reads"]

# Where a chunk that fails to decode raises: zarr's codec pipeline and the codecs themselves.
_DECODERS = ("zarr.codecs", "zarr.core.codec_pipeline", "numcodecs", "google_crc32c")


class StoreError(UserError):
    """A store that cannot be used for this job; the message says why."""


class StoreMismatch(StoreError):
    """The store was made by a job with other result-determining settings."""

    def __init__(self, location: str, differences: Sequence[str], hint: str | None = None) -> None:
        self.differences = list(differences)
        listing = "\n".join(f"  {line}" for line in self.differences)
        super().__init__(
            f"{location} holds a different job; these settings differ:\n{listing}\n"
            + (hint or "Use another store path, or delete the store to start over.")
        )


class StoreLocked(StoreError):
    """Another driver holds the store."""


def _raised_decoding(traceback: TracebackType | None) -> bool:
    while traceback is not None:
        module = traceback.tb_frame.f_globals.get("__name__", "")
        if module.startswith(_DECODERS):
            return True
        traceback = traceback.tb_next
    return False


@contextlib.contextmanager
def damaged_reads(location: str) -> Iterator[None]:
    """Inside, a chunk that fails to decode (a checksum mismatch, a truncated chunk) raises
    StoreDamaged naming the store, wherever the read happened (zarr, xarray, dask, datashader).
    Other errors pass through untouched.
    """
    try:
        yield
    except (ValueError, RuntimeError) as exc:
        if not _raised_decoding(exc.__traceback__):
            raise
        first = " ".join(str(exc).split()).split(". ")[0][:200]
        raise StoreDamaged(
            f"{location}: a chunk cannot be read ({type(exc).__name__}: {first}); "
            f"`dpfractal verify {location}` finds the damaged tiles, `--repair` recomputes them"
        ) from None
