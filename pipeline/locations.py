"""Where a store may live, as people write it: a local path, `file://PATH`, or an object-store
URL (`s3://bucket/prefix`, `gs://…`, `az://…`). Pure text handling: nothing here opens a store.
"""

from __future__ import annotations

from pathlib import Path
from urllib.parse import urlsplit

__all__ = [
    "OBJECT_SCHEMES",
    "SECRET_WORDS",
    "Location",
    "location_name",
    "parse_location",
    "public_options",
    "redact",
    "sibling",
]

# The object stores dpfractal reaches through obstore (S3 is the one tested).
OBJECT_SCHEMES = ("s3", "gs", "az")
# store_options whose names hold one of these are credentials: never saved, printed or logged.
SECRET_WORDS = (
    "secret",
    "token",
    "password",
    "access_key",
    "key_id",
    "account_key",
    "master_key",
    "encryption_key",
    "customer_key",
    "sas",
)

Location = Path | str  # a local folder (absolute) or an object-store URL


def parse_location(text: str | Path, base: Path | None = None) -> Location:
    """An absolute Path for a local store (relative to `base`, default the current folder), or
    the URL itself (without a trailing slash) for an object store; ValueError otherwise.
    """
    if isinstance(text, Path):
        return (base or Path.cwd()).joinpath(text).resolve()
    text = text.strip()
    if not text:
        raise ValueError("must be a non-empty path or URL")
    if "://" not in text:
        return (base or Path.cwd()).joinpath(text).resolve()
    parts = urlsplit(text)
    scheme = parts.scheme.lower()
    shown = f"{parts.scheme}://{parts.hostname or ''}/…"  # never the userinfo of the URL
    if scheme == "file":
        if parts.netloc not in ("", "localhost"):
            raise ValueError(f"{shown}: a file:// URL names no host (write file:///PATH)")
        return Path(parts.path).resolve()
    if scheme not in OBJECT_SCHEMES:
        known = ", ".join(f"{s}://" for s in OBJECT_SCHEMES)
        raise ValueError(
            f"{shown}: unsupported URL scheme {parts.scheme!r} (use a local path, file://, {known})"
        )
    if not parts.netloc:
        raise ValueError(f"{text}: no bucket in the URL (write {scheme}://BUCKET/PATH)")
    if parts.username or parts.password or parts.query:
        where = f"{scheme}://{parts.hostname}/…"
        raise ValueError(f"{where}: put credentials in store_options, not in the URL")
    path = parts.path.strip("/")
    if not path:  # its lease and its zoom stores live beside it: a store needs a folder
        raise ValueError(f"{text}: a store needs a path inside the bucket ({scheme}://BUCKET/PATH)")
    return f"{scheme}://{parts.netloc}/{path}"


def location_name(location: Location) -> str:
    """The store's own name: its last path component (`seed.zarr`)."""
    if isinstance(location, Path):
        return location.name
    return location.rstrip("/").rsplit("/", 1)[-1]


def sibling(location: Location, name: str) -> Location:
    """A location named `name` beside `location` (in the same folder or bucket prefix)."""
    if isinstance(location, Path):
        return location.parent / name
    scheme, _, rest = location.partition("://")
    bucket, _, path = rest.partition("/")
    folder = path.rsplit("/", 1)[0] if "/" in path else ""
    return f"{scheme}://{bucket}/" + (f"{folder}/{name}" if folder else name)


def public_options(options: dict[str, object]) -> dict[str, object]:
    """store_options without credentials: what may be saved, printed or logged."""
    return {
        key: value
        for key, value in options.items()
        if not any(word in key.lower() for word in SECRET_WORDS)
    }


# Environment variables whose values are credentials, wherever an error message may show them.
SECRET_ENVIRONMENT = (
    "AWS_SECRET_ACCESS_KEY",
    "AWS_ACCESS_KEY_ID",
    "AWS_SESSION_TOKEN",
    "AWS_SSE_CUSTOMER_KEY_BASE64",
    "AZURE_STORAGE_ACCOUNT_KEY",
    "AZURE_STORAGE_ACCESS_KEY",
    "AZURE_STORAGE_MASTER_KEY",
    "AZURE_STORAGE_SAS_KEY",
    "AZURE_CLIENT_SECRET",
    "GOOGLE_SERVICE_ACCOUNT_KEY",
)


def redact(text: str, options: dict[str, object]) -> str:
    """The text with every credential value (from the options or the environment) as ***."""
    import os

    secrets = [str(v) for k, v in options.items() if k not in public_options({k: v})]
    secrets += [os.environ[name] for name in SECRET_ENVIRONMENT if os.environ.get(name)]
    for secret in sorted(set(secrets), key=len, reverse=True):
        if len(secret) >= 4:
            text = text.replace(secret, "***")
    return text
