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

The proxy is lean, so that a run through it costs little more than a direct one
(scripts/bench_faults.py measures it): a thread per client connection on plain blocking sockets,
it parses only the start line and the headers that frame a message, sends each message's head
and body in one write, and opens the next request's server connection ahead (moto closes each
after one answer). Every socket has a timeout (IDLE_S, UPSTREAM_S, HOLD_S), and leaving the
context manager shuts every connection, which ends every thread.
"""

from __future__ import annotations

import contextlib
import random
import socket
import struct
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from urllib.parse import urlsplit

from http_messages import Head, Wire, parse_head, read_body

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
_ACCEPT_S = 0.5  # how soon the accepting thread sees that the proxy stops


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


def _reset(sock: socket.socket) -> None:
    # SO_LINGER 0: close() sends RST at once, as a dropped connection does.
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
    sock.close()


def _nodelay(sock: socket.socket, timeout: float) -> socket.socket:
    # No Nagle: a small message would wait on the peer's delayed ACK (tens of ms).
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    sock.settimeout(timeout)
    return sock


_ERRORS = (OSError, EOFError, ValueError)  # socket.timeout is an OSError


class FaultProxy:
    """The proxy as a context manager: `endpoint` is what the S3 clients are pointed at."""

    def __init__(self, upstream: str, faults: Faults | None = None) -> None:
        parts = urlsplit(upstream)
        self._upstream = (parts.hostname or "127.0.0.1", parts.port or 80)
        self._faults = faults or Faults()
        self._listener = socket.create_server(("127.0.0.1", 0))
        self._listener.settimeout(_ACCEPT_S)
        host, port = self._listener.getsockname()[:2]
        self.endpoint = f"http://{host}:{port}"
        self._lock = threading.Lock()
        self._stopping = threading.Event()
        self._open: set[socket.socket] = set()  # client connections, to end on exit
        self._threads: list[threading.Thread] = []
        self._spare: socket.socket | None = None

    @property
    def faults(self) -> Faults:
        """The faults in force (and their counts)."""
        return self._faults

    def inject(self, faults: Faults) -> None:
        """Apply other faults from the next request on."""
        self._faults = faults

    def __enter__(self) -> FaultProxy:
        self._open_spare()
        self._start(self._accept)
        return self

    def __exit__(self, *exc: object) -> None:
        self._stopping.set()
        with self._lock:
            ending, spare, self._spare = list(self._open), self._spare, None
        for sock in ending:  # each thread closes its own, once woken
            with contextlib.suppress(OSError):
                sock.shutdown(socket.SHUT_RDWR)  # wakes a thread waiting on it
        if spare is not None:
            spare.close()
        deadline = time.monotonic() + _ACCEPT_S + 5  # one waiting on the server: UPSTREAM_S
        for thread in list(self._threads):
            thread.join(timeout=max(0.0, deadline - time.monotonic()))
        self._listener.close()

    def _start(self, target: Callable[..., None], *args: object) -> None:
        thread = threading.Thread(target=target, args=args, daemon=True)
        self._threads = [t for t in self._threads if t.is_alive()] + [thread]
        thread.start()

    def _accept(self) -> None:
        while not self._stopping.is_set():
            try:
                client, _ = self._listener.accept()
            except TimeoutError:
                continue
            with self._lock:
                self._open.add(_nodelay(client, IDLE_S))
            self._start(self._serve, client)

    def _open_spare(self) -> None:
        """Open the next request's server connection now, off its path (moto answers one
        request a connection)."""
        with self._lock:
            if self._spare is not None or self._stopping.is_set():
                return
        try:
            spare = _nodelay(socket.create_connection(self._upstream, UPSTREAM_S), UPSTREAM_S)
        except OSError:
            return
        with self._lock:
            if self._spare is None and not self._stopping.is_set():
                self._spare, spare = spare, None
        if spare is not None:
            spare.close()

    def _serve(self, client: socket.socket) -> None:
        """One client connection: its requests, one after another, until it or a fault ends."""
        wire, kept = Wire(client), None
        try:
            go_on = True
            while go_on and not self._stopping.is_set():
                go_on, kept = self._request(parse_head(wire.until(b"\r\n\r\n")), wire, kept)
        except _ERRORS:
            pass  # the client went away, or sent what the proxy does not read
        finally:
            with self._lock:
                self._open.discard(client)
            client.close()
            if kept is not None:
                kept.sock.close()

    def _request(self, head: Head, wire: Wire, kept: Wire | None) -> tuple[bool, Wire | None]:
        """Answer one request, faults applied; whether the connection goes on, and the server
        connection kept for the next request."""
        client = wire.sock
        method, target = head.lines[0].decode("latin-1").split(" ")[:2]
        faults = self._faults
        fault, wait_s = faults.draw(method, target)
        if fault is not None:
            faults.count(fault)
        if fault == "outage":
            _reset(client)
            return False, kept
        if head.expect_continue:
            client.sendall(b"HTTP/1.1 100 Continue\r\n\r\n")
        body = read_body(wire, head, head.chunked or head.length is not None)
        if fault == "slowdown":
            client.sendall(_SLOWDOWN_HEAD + _SLOWDOWN)
            return not head.close, kept
        if fault == "latency":
            self._stopping.wait(wait_s)
        request = head.without(b"connection", b"expect") + body
        answer, kept = self._forward(request, method, kept)
        if answer is None or fault == "ambiguous_put":
            # The server has the write (or never answered); the client hears nothing until it
            # gives up and closes the connection (or the proxy stops).
            client.settimeout(HOLD_S)
            wire.rest()
            return False, kept
        response, data = answer
        out = response.without(b"connection")
        if response.length is None and not response.chunked and data:
            out = out[:-2] + b"Content-Length: %d\r\n\r\n" % len(data)  # framed by the close
        if fault == "reset" and method != "HEAD":
            client.sendall(out + data[: len(data) // 2])
            _reset(client)
            return False, kept
        client.sendall(out + data)  # one write: the head and body leave together
        if kept is None:
            self._open_spare()
        return not head.close, kept

    def _forward(
        self, request: bytes, method: str, kept: Wire | None
    ) -> tuple[tuple[Head, bytes] | None, Wire | None]:
        """One exchange with the server: its response (None if there was none), and the
        connection if the server keeps it open. A connection kept or opened ahead may have been
        closed by the server meanwhile: then once more, on a new one."""
        if kept is None:
            with self._lock:
                spare, self._spare = self._spare, None
            kept = None if spare is None else Wire(spare)
        for fresh in (False, True) if kept is not None else (True,):
            try:
                if fresh:
                    sock = socket.create_connection(self._upstream, UPSTREAM_S)
                    kept = Wire(_nodelay(sock, UPSTREAM_S))
                assert kept is not None
                kept.sock.sendall(request)
                head = parse_head(kept.until(b"\r\n\r\n"))
                status = int(head.lines[0].split(b" ", 2)[1])
                has_body = method != "HEAD" and status >= 200 and status not in (204, 304)
                data = read_body(kept, head, has_body)
            except _ERRORS:
                if kept is not None:
                    kept.sock.close()
                kept = None
                continue
            if head.close or (has_body and head.length is None and not head.chunked):
                kept.sock.close()
                kept = None
            return (head, data), kept
        return None, None
