"""Links move bytes, nothing else: serial, UDP out, UDP in, TCP client. All non-blocking.

One URL syntax in config and CLI:

- ``serial:/dev/ttySAC0:921600`` — a UART (opened through drivers.linux, pyserial)
- ``udpout:127.0.0.1:14550`` — send to a fixed peer (and read its replies)
- ``udpin:0.0.0.0:14540`` — listen; reply to whoever spoke (every peer heard in the last 10 s)
- ``tcp:127.0.0.1:5760`` — connect to a server (ArduPilot SITL), reconnecting when it drops

A write that cannot go out at once is dropped and counted, never waited for: the event loop
must not block longer than one IMU period.
"""

from __future__ import annotations

import errno
import socket
from dataclasses import dataclass

from mavnav.drivers.linux import open_serial

PEER_TIMEOUT_US = 10_000_000
TCP_RETRY_US = 1_000_000


class LinkError(ValueError):
    """A bad link URL; the message says what was expected."""


@dataclass
class LinkStats:
    bytes_in: int = 0
    bytes_out: int = 0
    drops: int = 0
    errors: int = 0
    last_error: str = ""


@dataclass(frozen=True, slots=True)
class LinkUrl:
    kind: str
    host_or_path: str
    number: int     # port or baud

    def __str__(self) -> str:
        return f"{self.kind}:{self.host_or_path}:{self.number}"


USAGE = "expected serial:/dev/ttyX:BAUD, udpout:HOST:PORT, udpin:HOST:PORT or tcp:HOST:PORT"


def parse_url(url: str) -> LinkUrl:
    """Split and check a link URL; :class:`LinkError` names what is wrong."""
    kind, sep, rest = url.partition(":")
    where, sep2, number = rest.rpartition(":")
    if not sep or not sep2 or kind not in ("serial", "udpout", "udpin", "tcp") or not where:
        raise LinkError(f"link {url!r}: {USAGE}")
    try:
        n = int(number)
    except ValueError:
        raise LinkError(f"link {url!r}: {number!r} is not a number ({USAGE})") from None
    if kind == "serial" and not 1200 <= n <= 4_000_000:
        raise LinkError(f"link {url!r}: baud {n} out of range")
    if kind != "serial" and not 0 < n < 65536:
        raise LinkError(f"link {url!r}: port {n} out of range")
    return LinkUrl(kind, where, n)


class SerialLink:
    def __init__(self, url: LinkUrl) -> None:
        self.name = str(url)
        self._port = open_serial(url.host_or_path, url.number)
        self.stats = LinkStats()

    def fileno(self) -> int | None:
        return self._port.fileno()

    def read(self, now_us: int = 0) -> bytes:
        try:
            data = self._port.read(4096)
        except OSError as exc:
            self.stats.errors += 1
            self.stats.last_error = str(exc)
            return b""
        self.stats.bytes_in += len(data)
        return data

    def write(self, data: bytes, now_us: int = 0) -> None:
        try:
            self._port.write(data)
            self.stats.bytes_out += len(data)
        except OSError as exc:   # SerialTimeoutException, unplugged adapter
            self.stats.drops += 1
            self.stats.last_error = str(exc)

    def close(self) -> None:
        self._port.close()


class UdpLink:
    """``udpout`` (fixed peer) or ``udpin`` (bound, replies to the peers heard)."""

    def __init__(self, url: LinkUrl) -> None:
        self.name = str(url)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.setblocking(False)
        self._fixed = url.kind == "udpout"
        if self._fixed:
            self._sock.bind(("0.0.0.0" if url.host_or_path not in ("127.0.0.1", "localhost") else "127.0.0.1", 0))
        else:
            self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self._sock.bind((url.host_or_path, url.number))
        self._peers: dict[tuple[str, int], int] = {}
        self._target = (url.host_or_path, url.number) if self._fixed else None
        self.stats = LinkStats()
        self._now_us = 0

    @property
    def local_address(self) -> tuple[str, int]:
        return self._sock.getsockname()

    def fileno(self) -> int | None:
        return self._sock.fileno()

    def read(self, now_us: int = 0) -> bytes:
        self._now_us = now_us
        chunks = []
        while True:
            try:
                data, peer = self._sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as exc:      # ICMP port unreachable from a previous send, etc.
                self.stats.errors += 1
                self.stats.last_error = str(exc)
                break
            chunks.append(data)
            self._peers[peer] = now_us
        data = b"".join(chunks)
        self.stats.bytes_in += len(data)
        return data

    def write(self, data: bytes, now_us: int = 0) -> None:
        self._now_us = now_us
        if self._fixed:
            targets = [self._target]
        else:
            self._peers = {p: t for p, t in self._peers.items() if now_us - t <= PEER_TIMEOUT_US}
            targets = list(self._peers)
        for target in targets:
            try:
                self._sock.sendto(data, target)
                self.stats.bytes_out += len(data)
            except (BlockingIOError, InterruptedError):
                self.stats.drops += 1
            except OSError as exc:
                self.stats.errors += 1
                self.stats.last_error = str(exc)

    def close(self) -> None:
        self._sock.close()


class TcpLink:
    """TCP client (e.g. ArduPilot SITL's SERIAL1 on 5762); reconnects every second while down."""

    def __init__(self, url: LinkUrl) -> None:
        self.name = str(url)
        self._address = (url.host_or_path, url.number)
        self._sock: socket.socket | None = None
        self._connected = False
        self._retry_at_us = 0
        self.stats = LinkStats()
        self._connect(0)

    def _connect(self, now_us: int) -> None:
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._sock.setblocking(False)
        self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        code = self._sock.connect_ex(self._address)
        self._connected = code == 0
        if code not in (0, errno.EINPROGRESS, errno.EALREADY):
            self._drop(now_us, OSError(code, errno.errorcode.get(code, str(code))))

    def _drop(self, now_us: int, exc: OSError) -> None:
        self.stats.errors += 1
        self.stats.last_error = str(exc)
        if self._sock is not None:
            self._sock.close()
        self._sock, self._connected = None, False
        self._retry_at_us = now_us + TCP_RETRY_US

    def fileno(self) -> int | None:
        return self._sock.fileno() if self._sock is not None else None

    def _ready(self, now_us: int) -> bool:
        if self._sock is None:
            if now_us >= self._retry_at_us:
                self._connect(now_us)
            return self._connected
        if not self._connected:
            err = self._sock.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR)
            if err:
                self._drop(now_us, OSError(err, errno.errorcode.get(err, str(err))))
                return False
            try:
                self._sock.getpeername()
                self._connected = True
            except OSError:
                return False
        return True

    def read(self, now_us: int = 0) -> bytes:
        if not self._ready(now_us):
            return b""
        try:
            data = self._sock.recv(65536)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError as exc:
            self._drop(now_us, exc)
            return b""
        if not data:
            self._drop(now_us, OSError(errno.ECONNRESET, "connection closed by peer"))
            return b""
        self.stats.bytes_in += len(data)
        return data

    def write(self, data: bytes, now_us: int = 0) -> None:
        if not self._ready(now_us):
            self.stats.drops += 1
            return
        try:
            sent = self._sock.send(data)
            self.stats.bytes_out += sent
            if sent < len(data):
                self.stats.drops += 1
        except (BlockingIOError, InterruptedError):
            self.stats.drops += 1
        except OSError as exc:
            self._drop(now_us, exc)

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()


def open_link(url: str):
    """Open a link from its URL."""
    spec = parse_url(url)
    if spec.kind == "serial":
        return SerialLink(spec)
    if spec.kind in ("udpout", "udpin"):
        return UdpLink(spec)
    return TcpLink(spec)
