"""Store locations as people write them, and which store options are credentials."""

from __future__ import annotations

from pathlib import Path

import pytest

from pipeline.locations import location_name, parse_location, public_options, redact, sibling


def test_paths_and_urls() -> None:
    base = Path("/data/jobs")
    assert parse_location("maps/seed.zarr", base) == Path("/data/jobs/maps/seed.zarr")
    assert parse_location("file:///tmp/x.zarr") == Path("/tmp/x.zarr")
    assert parse_location("s3://bucket/maps/seed.zarr/") == "s3://bucket/maps/seed.zarr"
    assert location_name("s3://bucket/maps/seed.zarr") == "seed.zarr"
    assert sibling("s3://bucket/maps/seed.zarr", "z.zarr") == "s3://bucket/maps/z.zarr"
    assert sibling("s3://bucket/seed.zarr", "z.zarr") == "s3://bucket/z.zarr"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("ftp://user:hunter22@host/x.zarr", "unsupported URL scheme 'ftp'"),
        ("s3://bucket", "a store needs a path inside the bucket"),
        ("s3:///x.zarr", "no bucket in the URL"),
        ("file://elsewhere/x.zarr", "a file:// URL names no host"),
        ("s3://key:hunter22@bucket/x.zarr", "put credentials in store_options"),
        ("", "must be a non-empty path or URL"),
    ],
)
def test_bad_locations_say_why_without_the_credentials(text: str, message: str) -> None:
    with pytest.raises(ValueError, match=message) as error:
        parse_location(text)
    assert "hunter22" not in str(error.value)


def test_credentials_are_never_public_and_are_redacted(monkeypatch: pytest.MonkeyPatch) -> None:
    options = {
        "endpoint": "https://s3.example",
        "region": "eu-west-1",
        "aws_secret_access_key": "s3cr3t-one",
        "aws_access_key_id": "AKIDEXAMPLE",
        "master_key": "azure-master",
        "aws_sse_customer_key_base64": "c3NlLWtleQ==",
    }
    assert public_options(options) == {"endpoint": "https://s3.example", "region": "eu-west-1"}
    monkeypatch.setenv("AWS_SESSION_TOKEN", "token-from-env")
    text = "failed with s3cr3t-one, AKIDEXAMPLE, azure-master and token-from-env"
    assert redact(text, options) == "failed with ***, ***, *** and ***"
