"""A fault-injecting HTTP proxy on 127.0.0.1, between dpfractal and the S3 server (moto).

Every request is forwarded to the server as it came (HTTP/1.1 keep-alive towards the client, and
towards the server where it keeps a connection open), unless the proxy's `Faults` say otherwise:

- `slowdown`: answer 503 SlowDown (S3's throttling reply) without forwarding;
- `reset`: forward, then send the response's headers and half its body and reset the
  connection (TCP RST), as a dropped connection mid-body does;
- `latency`: wait `latency_s` before forwarding;
- `ambiguous_put`: forward a PUT (the server stores it), then never answer: the client
  times out not knowing whether the write happened;
- `outage(seconds)`: for that long, reset every connection as soon as it sends a request.

Each fault hits a request with its own probability, drawn from a seeded generator, and is
counted (`counts`), so a test can assert that the faults it asked for really happened.

The proxy is one asyncio event loop on a thread of its own, with no thread per connection: it
parses only the start line and the headers that frame a message, sends each message's head and
body in one write, and opens the next request's server connection ahead (moto closes each after
one answer). scripts/bench_faults.py measures what it costs. Every wait is bounded (IDLE_S,
UPSTREAM_S, HOLD_S), and leaving the context manager stops the loop and closes every connection.
"""

from __future__ import annotations

import asyncio
import contextlib
import random
import socket
import struct
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from urllib.parse import urlsplit

__all__ = ["FaultProxy", "Faults"]

_SLOWDOWN = (
    b'<?xml version="1.0" encoding="UTF-8"?>\n<Error><Code>SlowDown</Code>'
    b"<Message>Please reduce your request rate.</Message></Error>"
)
_SLOWDOWN_HEAD = (
    b"HTTP/1.1 503 Slow Down\r\nContent-Type: application/xml\r\n"
    b"Content-Length: %d\r\n\r\n" % len(_SLOWDOWN)
)
# Bounds on every wait: a client's keep-alive connection idle between requests, one exchange
# with the server (http.client's timeout before), and a connection held unanswered.
IDLE_S = 120.0
UPSTREAM_S = 30.0
HOLD_S = 300.0


@dataclass
class Faults:
    """What the proxy does to requests: a probability per fault, and which methods it hits."""

    slowdown: float = 0.0
    reset: float = 0.0
    latency: float = 0.0
    latency_s: tuple[float, float] = (0.5, 2.0)
    ambiguous_put: float = 0.0
    # Which requests a fault may hit: by method, and by key fragment (e.g. "/status/").
    methods: frozenset[str] = frozenset({"GET", "PUT", "HEAD", "POST", "DELETE"})
    only_keys: str | None = None
    seed: int = 0
    outage_until: float = 0.0
    counts: Counter[str] = field(default_factory=Counter)

    def __post_init__(self) -> None:
        self._random = random.Random(self.seed)
        self._lock = threading.Lock()
        self._requests = 0
        self._outage: tuple[int, float] | None = None

    def outage(self, seconds: float, after: int = 0) -> None:
        """Reset every connection for `seconds`, from `after` requests on."""
        with self._lock:
            self._outage = (self._requests + after, seconds)
            self.outage_until = 0.0

    @property
    def requests(self) -> int:
        """How many requests the proxy has drawn faults for."""
        return self._requests

    def draw(self, method: str, path: str) -> tuple[str | None, float]:
        """The fault (if any) for one request, and how long it waits first (a latency spike),
        both drawn from the seeded generator at once, under the lock."""
        with self._lock:
            self._requests += 1
            if self._outage is not None and self._requests > self._outage[0]:
                self.outage_until = time.monotonic() + self._outage[1]
                self._outage = None
        if time.monotonic() < self.outage_until:
            return "outage", 0.0
        if method not in self.methods or (self.only_keys and self.only_keys not in path):
            return None, 0.0
        with self._lock:
            for name in ("slowdown", "reset", "latency", "ambiguous_put"):
                if name == "ambiguous_put" and method != "PUT":
                    continue
                if self._random.random() < getattr(self, name):
                    wait = self._random.uniform(*self.latency_s) if name == "latency" else 0.0
                    return name, wait
        return None, 0.0

    def count(self, name: str) -> None:
        with self._lock:
            self.counts[name] += 1


@dataclass(frozen=True)
class _Head:
    """A message's start line and headers, as they came, with what frames its body."""

    lines: list[bytes]  # the start line, then one line a header
    length: int | None  # Content-Length, or None
    chunked: bool
    close: bool  # "Connection: close"
    expect_continue: bool

    def without(self, *names: bytes) -> bytes:
        """The head as it came, less the named headers (lower case), up to its blank line."""
        kept = [line for line in self.lines[1:] if _name(line) not in names]
        return b"\r\n".join([self.lines[0], *kept, b"", b""])


def _name(line: bytes) -> bytes:
    return line.partition(b":")[0].strip().lower()


def _parse(raw: bytes) -> _Head:
    lines = raw.split(b"\r\n")
    values = {_name(line): line.partition(b":")[2].strip().lower() for line in lines[1:]}
    length = values.get(b"content-length")
    return _Head(
        lines,
        None if length is None else int(length),
        b"chunked" in values.get(b"transfer-encoding", b""),
        b"close" in values.get(b"connection", b""),
        b"100-continue" in values.get(b"expect", b""),
    )


async def _body(reader: asyncio.StreamReader, head: _Head, has_body: bool) -> bytes:
    """A message's body as it came on the wire (chunked framing kept)."""
    if not has_body or head.length == 0:
        return b""
    if head.length is not None:
        return await reader.readexactly(head.length)
    if not head.chunked:
        return await reader.read()  # a response framed by the end of its connection
    body = bytearray()
    while size := int((line := await reader.readuntil(b"\r\n")).split(b";", 1)[0], 16):
        body += line + await reader.readexactly(size + 2)
    body += line
    while (line := await reader.readuntil(b"\r\n")) != b"\r\n":  # trailers, a blank line
        body += line
    return bytes(body + line)


def _reset(writer: asyncio.StreamWriter) -> None:
    # SO_LINGER 0: closing sends RST at once, as a dropped connection does.
    writer.get_extra_info("socket").setsockopt(
        socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0)
    )
    writer.transport.abort()


_Connection = tuple[asyncio.StreamReader, asyncio.StreamWriter]
_ERRORS = (OSError, EOFError, ValueError, TimeoutError, asyncio.LimitOverrunError)


class FaultProxy:
    """The proxy as a context manager: `endpoint` is what the S3 clients are pointed at."""

    def __init__(self, upstream: str, faults: Faults | None = None) -> None:
        parts = urlsplit(upstream)
        self._upstream = (parts.hostname or "127.0.0.1", parts.port or 80)
        self._faults = faults or Faults()
        self._listener = socket.create_server(("127.0.0.1", 0))
        host, port = self._listener.getsockname()[:2]
        self.endpoint = f"http://{host}:{port}"
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._loop.run_forever, daemon=True)
        self._connections: set[asyncio.Task[None]] = set()
        self._spare: asyncio.Task[_Connection] | None = None

    @property
    def faults(self) -> Faults:
        """The faults in force (and their counts)."""
        return self._faults

    def inject(self, faults: Faults) -> None:
        """Apply other faults from the next request on."""
        self._faults = faults

    def __enter__(self) -> FaultProxy:
        self._thread.start()
        asyncio.run_coroutine_threadsafe(self._start(), self._loop).result(timeout=10)
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            asyncio.run_coroutine_threadsafe(self._stop(), self._loop).result(timeout=10)
        finally:
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(timeout=10)
            if not self._thread.is_alive():
                self._loop.close()

    async def _start(self) -> None:
        # asyncio sets TCP_NODELAY on every TCP connection it makes or accepts.
        self._server = await asyncio.start_server(self._serve, sock=self._listener)
        self._open_spare()

    async def _stop(self) -> None:
        self._server.close()
        for connection in self._connections:
            connection.cancel()  # held ones included: their clients see the connection close
        await asyncio.gather(*self._connections, return_exceptions=True)
        if (spare := self._take_spare()) is not None:
            with contextlib.suppress(*_ERRORS, asyncio.CancelledError):
                (await spare)[1].close()

    def _open_spare(self) -> None:
        """Open the next request's server connection now, off its path (moto answers one
        request a connection)."""
        if self._spare is None:
            self._spare = asyncio.ensure_future(asyncio.open_connection(*self._upstream))

    def _take_spare(self) -> asyncio.Task[_Connection] | None:
        spare, self._spare = self._spare, None
        return spare

    async def _serve(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        """One client connection: its requests, one after another, until it or a fault ends."""
        task = asyncio.current_task()
        assert task is not None
        self._connections.add(task)
        kept: _Connection | None = None
        try:
            go_on = True
            while go_on:
                async with asyncio.timeout(IDLE_S):
                    raw = await reader.readuntil(b"\r\n\r\n")
                go_on, kept = await self._request(_parse(raw[:-4]), reader, writer, kept)
        except _ERRORS:
            pass  # the client went away, or sent what the proxy does not read
        finally:
            self._connections.discard(task)
            if kept is not None:
                kept[1].close()
            writer.close()

    async def _request(
        self,
        head: _Head,
        reader: asyncio.StreamReader,
        writer: asyncio.StreamWriter,
        kept: _Connection | None,
    ) -> tuple[bool, _Connection | None]:
        """Answer one request, faults applied; whether the connection goes on, and the server
        connection kept for the next request."""
        method = head.lines[0].split(b" ", 1)[0].decode("latin-1")
        faults = self._faults
        fault, wait_s = faults.draw(method, head.lines[0].split(b" ")[1].decode("latin-1"))
        if fault is not None:
            faults.count(fault)
        if fault == "outage":
            _reset(writer)
            return False, kept
        if head.expect_continue:
            writer.write(b"HTTP/1.1 100 Continue\r\n\r\n")
        async with asyncio.timeout(UPSTREAM_S):
            body = await _body(reader, head, head.chunked or head.length is not None)
        if fault == "slowdown":
            writer.write(_SLOWDOWN_HEAD + _SLOWDOWN)
            await writer.drain()
            return not head.close, kept
        if fault == "latency":
            await asyncio.sleep(wait_s)
        answer, kept = await self._forward(head.without(b"connection", b"expect") + body, kept)
        if answer is None or fault == "ambiguous_put":
            # The server has the write (or never answered); the client hears nothing until it
            # gives up and closes the connection.
            async with asyncio.timeout(HOLD_S):
                await reader.read()
            return False, kept
        response, data = answer
        out = response.without(b"connection")
        if response.length is None and not response.chunked and data:
            out = out[:-2] + b"Content-Length: %d\r\n\r\n" % len(data)  # framed by the close
        if fault == "reset" and method != "HEAD":
            writer.write(out + data[: len(data) // 2])
            await writer.drain()
            _reset(writer)
            return False, kept
        writer.write(out + data)  # one write: the head and body leave together
        await writer.drain()
        self._open_spare()
        return not head.close, kept

    async def _forward(
        self, request: bytes, kept: _Connection | None
    ) -> tuple[tuple[_Head, bytes] | None, _Connection | None]:
        """One exchange with the server: its response (None if there was none), and the
        connection if the server keeps it open. A connection kept or opened ahead may have been
        closed by the server meanwhile: then once more, on a new one."""
        method = request.split(b" ", 1)[0]
        ahead = kept is not None or self._spare is not None
        for fresh in (False, True) if ahead else (True,):
            try:
                async with asyncio.timeout(UPSTREAM_S):
                    if kept is None:
                        spare = None if fresh else self._take_spare()
                        kept = await (spare or asyncio.open_connection(*self._upstream))
                    kept[1].write(request)
                    head = _parse((await kept[0].readuntil(b"\r\n\r\n"))[:-4])
                    status = int(head.lines[0].split(b" ", 2)[1])
                    has_body = method != b"HEAD" and status >= 200 and status not in (204, 304)
                    data = await _body(kept[0], head, has_body)
            except _ERRORS:
                if kept is not None:
                    kept[1].close()
                kept = None
                continue
            if head.close or (has_body and head.length is None and not head.chunked):
                kept[1].close()
                kept = None
            return (head, data), kept
        return None, None
