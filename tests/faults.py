"""A fault-injecting HTTP proxy on 127.0.0.1, between dpfractal and the S3 server (moto).

Every request is forwarded to the server as it came (one upstream connection per client
connection, HTTP/1.1 keep-alive both ways), unless the proxy's `Faults` say otherwise:

- `slowdown`: answer 503 SlowDown (S3's throttling reply) without forwarding;
- `reset`: forward, then send the response's headers and half its body and reset the
  connection (TCP RST), as a dropped connection mid-body does;
- `latency`: wait `latency_s` before forwarding;
- `ambiguous_put`: forward a PUT (the server stores it), then never answer: the client
  times out not knowing whether the write happened;
- `outage(seconds)`: for that long, reset every connection as soon as it sends a request.

Each fault hits a request with its own probability, drawn from a seeded generator, and is
counted (`counts`), so a test can assert that the faults it asked for really happened.
"""

from __future__ import annotations

import http.client
import random
import socket
import socketserver
import struct
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler
from urllib.parse import urlsplit

__all__ = ["FaultProxy", "Faults"]

_SLOWDOWN = (
    b'<?xml version="1.0" encoding="UTF-8"?>\n<Error><Code>SlowDown</Code>'
    b"<Message>Please reduce your request rate.</Message></Error>"
)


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


def _reset(connection: socket.socket) -> None:
    # SO_LINGER 0: close() sends RST at once, as a dropped connection does.
    connection.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
    connection.close()


class _Handler(BaseHTTPRequestHandler):
    protocol_version = "HTTP/1.1"
    # Headers and body leave in separate writes: with Nagle's algorithm the body would wait on
    # the client's delayed ACK (tens of ms a request), which is the proxy's cost, not a fault.
    disable_nagle_algorithm = True
    server: _Server

    def log_message(self, format: str, *args: object) -> None:  # noqa: A002
        pass  # no request log on the terminal

    def _upstream(self) -> http.client.HTTPConnection:
        if getattr(self, "_connection", None) is None:
            self._connection = http.client.HTTPConnection(*self.server.upstream, timeout=30)
            self._connection.connect()
            self._connection.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        return self._connection

    def _forward(self) -> tuple[int, str, list[tuple[str, str]], bytes] | None:
        length = int(self.headers.get("Content-Length", 0) or 0)
        body = self.rfile.read(length) if length else None
        headers = {k: v for k, v in self.headers.items() if k.lower() != "connection"}
        for attempt in range(2):  # the server may have closed an idle upstream connection
            try:
                connection = self._upstream()
                connection.request(self.command, self.path, body=body, headers=headers)
                response = connection.getresponse()
                data = response.read()
                return response.status, response.reason, response.getheaders(), data
            except (http.client.HTTPException, OSError):
                self._connection = None
                if attempt:
                    return None
        return None

    def _handle(self) -> None:
        faults = self.server.faults
        fault, wait_s = faults.draw(self.command, self.path)
        if fault is not None:
            faults.count(fault)
        if fault == "outage":
            self.close_connection = True
            _reset(self.connection)
            return
        if fault == "slowdown":
            length = int(self.headers.get("Content-Length", 0) or 0)
            if length:
                self.rfile.read(length)
            self.send_response(503, "Slow Down")
            self.send_header("Content-Type", "application/xml")
            self.send_header("Content-Length", str(len(_SLOWDOWN)))
            self.end_headers()
            self.wfile.write(_SLOWDOWN)
            return
        if fault == "latency":
            time.sleep(wait_s)
        answer = self._forward()
        if answer is None or fault == "ambiguous_put":
            # The server has the write (or never answered); the client hears nothing until it
            # gives up, and the connection is then gone.
            self.close_connection = True
            self.server.hold(self.connection)
            return
        status, reason, headers, data = answer
        self.send_response_only(status, reason)
        for name, value in headers:
            if name.lower() not in ("connection", "transfer-encoding", "content-length"):
                self.send_header(name, value)
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        if fault == "reset" and self.command != "HEAD":
            self.wfile.write(data[: len(data) // 2])
            self.wfile.flush()
            self.close_connection = True
            _reset(self.connection)
            return
        if self.command != "HEAD":
            self.wfile.write(data)

    do_GET = do_PUT = do_POST = do_DELETE = do_HEAD = _handle


class _Server(socketserver.ThreadingMixIn, socketserver.TCPServer):
    daemon_threads = True
    allow_reuse_address = True

    def __init__(self, upstream: tuple[str, int], faults: Faults) -> None:
        super().__init__(("127.0.0.1", 0), _Handler)
        self.upstream = upstream
        self.faults = faults
        self._held: list[socket.socket] = []

    def hold(self, connection: socket.socket) -> None:
        """Keep a connection open, unanswered, until the proxy stops."""
        self._held.append(connection.dup())

    def shutdown_request(self, request: socket.socket) -> None:  # type: ignore[override]
        try:
            super().shutdown_request(request)
        except OSError:
            pass  # already reset

    def close_held(self) -> None:
        for connection in self._held:
            connection.close()


class FaultProxy:
    """The proxy as a context manager: `endpoint` is what the S3 clients are pointed at."""

    def __init__(self, upstream: str, faults: Faults | None = None) -> None:
        parts = urlsplit(upstream)
        self._server = _Server(
            (parts.hostname or "127.0.0.1", parts.port or 80), faults or Faults()
        )
        host, port = self._server.server_address[:2]
        self.endpoint = f"http://{host}:{port}"
        self._thread = threading.Thread(target=self._server.serve_forever, daemon=True)

    @property
    def faults(self) -> Faults:
        """The faults in force (and their counts)."""
        return self._server.faults

    def inject(self, faults: Faults) -> None:
        """Apply other faults from the next request on."""
        self._server.faults = faults

    def __enter__(self) -> FaultProxy:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._server.shutdown()
        self._server.close_held()
        self._server.server_close()
