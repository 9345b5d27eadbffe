"""Retrying an object store's requests: which errors pass, how long to wait, one-line reasons.

obstore retries 5xx answers, refused connections and timeouts of reads by itself, but not a
body cut off mid-response (a reset after the headers) and not a write whose answer never came
(an ambiguous PUT: the server may hold it). Both are everyday on a busy object store, and a
chunk write or a listing is safe to repeat, so dpfractal repeats every request that failed in
passing, with exponential backoff and full jitter, until the policy's budget is spent; then
`StoreUnavailable` names the store, the operation and the key in one line.
(tests/test_object_faults.py injects each fault through a proxy in front of the S3 server.)
"""

from __future__ import annotations

import asyncio
import random
import re
import time
from collections.abc import Awaitable, Callable, Mapping
from dataclasses import dataclass
from datetime import timedelta
from typing import Any, TypeVar

from pipeline.errors import RunFailed

__all__ = [
    "RETRY_KEYS",
    "RetryPolicy",
    "StoreUnavailable",
    "is_transient",
    "one_line",
    "retry",
    "retry_async",
]

Reply = TypeVar("Reply")

# The store_options keys that set the policy (obstore's names where it has them).
RETRY_KEYS = ("max_retries", "retry_timeout", "init_backoff", "max_backoff", "backoff_base")

# Words in a transport failure (no answer, or half of one) that mean it may pass.
_TRANSPORT = re.compile(
    r"error sending request|body error|connection|reset by peer|broken pipe|timed out|"
    r"operation timed out|dropped|incomplete message|unexpected eof",
    re.IGNORECASE,
)
# The services' codes for "busy" or "failed inside": worth asking again (S3's SlowDown, ...).
_BUSY_CODES = {
    "SlowDown",
    "InternalError",
    "ServiceUnavailable",
    "RequestTimeout",
    "Throttling",
    "ThrottlingException",
    "RequestLimitExceeded",
    "TooManyRequests",
    "OperationTimedOut",
}
# obstore's errors that are answers, not failures: repeating the request changes nothing.
_ANSWERS = (
    "AlreadyExistsError",
    "NotFoundError",
    "NotModifiedError",
    "PermissionDeniedError",
    "PreconditionError",
    "UnauthenticatedError",
    "InvalidPathError",
    "NotSupportedError",
    "UnknownConfigurationKeyError",
)


class StoreUnavailable(RunFailed):
    """The object store kept failing a request for longer than the retry budget: exit 1."""


def _seconds(value: Any, name: str) -> float:
    if isinstance(value, timedelta):
        return value.total_seconds()
    text = str(value).strip().lower()
    match = re.fullmatch(r"([0-9.]+)\s*(ms|s|m|min)?", text)
    if match is None:
        raise ValueError(f"store_options.{name}: expected seconds (e.g. 30 or '30s'), got {value}")
    number = float(match.group(1))
    return number * {"ms": 1e-3, "s": 1.0, None: 1.0, "m": 60.0, "min": 60.0}[match.group(2)]


@dataclass(frozen=True)
class RetryPolicy:
    """How often and how long to repeat a failing request (s).

    The defaults ride out an outage of about half a minute: a few seconds of resets, a burst
    of SlowDown answers, a lost answer to a write.
    """

    max_retries: int = 10
    retry_timeout: float = 30.0
    init_backoff: float = 0.1
    max_backoff: float = 4.0
    backoff_base: float = 2.0

    def __post_init__(self) -> None:
        if self.max_retries < 0 or self.retry_timeout < 0:
            raise ValueError("store_options: max_retries and retry_timeout must be >= 0")
        if not 0 < self.init_backoff <= self.max_backoff or self.backoff_base < 1:
            raise ValueError(
                "store_options: expected 0 < init_backoff <= max_backoff and backoff_base >= 1"
            )

    @classmethod
    def from_options(cls, options: Mapping[str, Any]) -> RetryPolicy:
        """The policy that store_options set (the rest keep their defaults)."""
        values: dict[str, Any] = {}
        for name in RETRY_KEYS:
            if name not in options:
                continue
            value = options[name]
            if name == "max_retries":
                values[name] = int(value)
            elif name == "backoff_base":
                values[name] = float(value)
            else:
                values[name] = _seconds(value, name)
        return cls(**values)

    def obstore_config(self) -> dict[str, Any]:
        """obstore's own RetryConfig with the same settings, for what it retries itself."""
        return {
            "max_retries": self.max_retries,
            "retry_timeout": timedelta(seconds=self.retry_timeout),
            "backoff": {
                "init_backoff": timedelta(seconds=self.init_backoff),
                "max_backoff": timedelta(seconds=self.max_backoff),
                "base": self.backoff_base,
            },
        }

    def delays(self) -> Callable[[int], float]:
        """The wait before retry n (0, 1, ...): full jitter under an exponential cap."""

        def delay(attempt: int) -> float:
            cap = min(self.max_backoff, self.init_backoff * self.backoff_base**attempt)
            return random.uniform(0.0, cap)

        return delay


def is_transient(exc: BaseException) -> bool:
    """Whether a request that raised `exc` may succeed if sent again.

    Judged on the error's own line, not on the `Debug` dump after it (which names settings
    such as `retry_timeout`): a service's error code, else the HTTP status, else the words of a
    transport failure. tests/test_object_faults.py pins NoSuchBucket as an answer.
    """
    if type(exc).__name__ in _ANSWERS or isinstance(exc, FileNotFoundError | PermissionError):
        return False
    if isinstance(exc, ConnectionError | TimeoutError):
        return True
    text = " ".join(str(exc).split()).split(" Debug source:")[0]
    code = re.search(r"<Code>(.*?)</Code>", text)
    if code:
        return code.group(1) in _BUSY_CODES
    status = re.search(r"status code: (\d{3})", text)
    if status:
        return status.group(1)[0] == "5" or status.group(1) == "429"
    return bool(_TRANSPORT.search(text))


def one_line(exc: BaseException) -> str:
    """An object-store error as one readable line: the service's code and message, or the
    innermost reason of a transport failure, never the Rust `Debug` dump that follows it.
    """
    text = " ".join(str(exc).split())
    code, message = (
        re.search(r"<Code>(.*?)</Code>", text),
        re.search(r"<Message>(.*?)</Message>", text),
    )
    if code:
        return code.group(1) + (f": {message.group(1)}" if message else "")
    text = text.split(" Debug source:")[0]
    text = re.sub(r"^Generic \w+ error: ", "", text)
    text = text.replace("HTTP error: ", "")
    if "error sending request" in text or "Connection refused" in text:
        return "the endpoint does not answer (" + text.split(" - ")[-1][:160] + ")"
    return text[:240]


class _Attempts:
    """The bookkeeping of one retried request: when to wait, and when to give up."""

    def __init__(self, policy: RetryPolicy, location: str, operation: str) -> None:
        self.policy, self.location, self.operation = policy, location, operation
        self.start = time.monotonic()
        self.tries = 0
        self._delay = policy.delays()

    def wait_after(self, exc: Exception) -> float:
        """Seconds to wait before the next try; re-raises an answer, gives up past the budget."""
        if not is_transient(exc):
            raise exc
        wait = self._delay(self.tries)
        self.tries += 1
        spent = time.monotonic() - self.start
        if self.tries > self.policy.max_retries or spent + wait > self.policy.retry_timeout:
            raise StoreUnavailable(
                f"{self.location}: {self.operation} failed {self.tries} times in {spent:.0f} s "
                f"({one_line(exc)}); the store did not recover within the retry budget "
                "(store_options: retry_timeout, max_retries)"
            ) from None
        return wait


def retry(policy: RetryPolicy, location: str, operation: str, call: Callable[[], Reply]) -> Reply:
    """`call()` until it succeeds, raises an answer, or the policy's budget is spent."""
    attempts = _Attempts(policy, location, operation)
    while True:
        try:
            return call()
        except Exception as exc:
            time.sleep(attempts.wait_after(exc))


async def retry_async(
    policy: RetryPolicy, location: str, operation: str, call: Callable[[], Awaitable[Reply]]
) -> Reply:
    """`retry` for a coroutine function (zarr's store methods)."""
    attempts = _Attempts(policy, location, operation)
    while True:
        try:
            return await call()
        except Exception as exc:
            await asyncio.sleep(attempts.wait_after(exc))
