"""HTTP/1.1 messages as they come on a socket, for the fault proxy (tests/faults.py): a head
parsed only for what frames its body, and a body read as framed (chunked framing kept)."""

from __future__ import annotations

import contextlib
import socket
from dataclasses import dataclass

__all__ = ["Head", "Wire", "parse_head", "read_body"]

PIECE = 1 << 16  # one recv, and the longest head read


@dataclass(frozen=True)
class Head:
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


def parse_head(raw: bytes) -> Head:
    """A head, from its bytes up to and with its blank line."""
    lines = raw[:-4].split(b"\r\n")
    values = {_name(line): line.partition(b":")[2].strip().lower() for line in lines[1:]}
    length = values.get(b"content-length")
    return Head(
        lines,
        None if length is None else int(length),
        b"chunked" in values.get(b"transfer-encoding", b""),
        b"close" in values.get(b"connection", b""),
        b"100-continue" in values.get(b"expect", b""),
    )


class Wire:
    """A connection read as HTTP messages come: up to a separator, a length, or its end; each
    recv waits at most the socket's timeout."""

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self._buffer = bytearray()

    def _more(self) -> None:
        if not (data := self.sock.recv(PIECE)):
            raise EOFError("connection closed")
        self._buffer += data

    def until(self, separator: bytes) -> bytes:
        while (end := self._buffer.find(separator)) < 0:
            if len(self._buffer) > PIECE:
                raise ValueError("a head longer than the proxy reads")
            self._more()
        return self._take(end + len(separator))

    def exactly(self, n: int) -> bytes:
        while len(self._buffer) < n:
            self._more()
        return self._take(n)

    def rest(self) -> bytes:
        with contextlib.suppress(EOFError):
            while True:
                self._more()
        return self._take(len(self._buffer))

    def _take(self, n: int) -> bytes:
        data = bytes(self._buffer[:n])
        del self._buffer[:n]
        return data


def read_body(wire: Wire, head: Head, has_body: bool) -> bytes:
    """A message's body as it came on the wire (chunked framing kept)."""
    if not has_body or head.length == 0:
        return b""
    if head.length is not None:
        return wire.exactly(head.length)
    if not head.chunked:
        return wire.rest()  # a response framed by the end of its connection
    body = bytearray()
    while size := int((line := wire.until(b"\r\n")).split(b";", 1)[0], 16):
        body += line + wire.exactly(size + 2)
    body += line
    while (line := wire.until(b"\r\n")) != b"\r\n":  # trailers, then a blank line
        body += line
    return bytes(body + line)
