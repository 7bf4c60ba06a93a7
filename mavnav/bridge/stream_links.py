"""Byte-stream links: a UART, a TCP client and a TCP server. Writes never wait.

Each ``write`` is one MAVLink frame. What the OS does not take at once is kept in a
:class:`mavnav.drivers.queued_port.QueuedPort` up to its bound; a frame that does not fit is
dropped whole and counted in ``stats.drops`` (a stream must never carry half a frame).

``tcpin`` serves one client at a time, like ArduPilot's TCP serial ports: a second connection
is refused while the first is alive, and replaces it once the first has been silent for
:data:`mavnav.bridge.links.PEER_TIMEOUT_US` (a ground station that crashed and came back).
"""

from __future__ import annotations

import errno
import socket

from mavnav.bridge.links import PEER_TIMEOUT_US, LinkStats, LinkUrl, resolve
from mavnav.drivers.linux import open_serial
from mavnav.drivers.queued_port import QueuedPort

TCP_RETRY_US = 1_000_000
# bytes taken per read: ≈ 15 small frames, what one callback decodes (mavnav/bridge/input_budget.py);
# the rest waits in the kernel (TCP's flow control slows a flooding peer). Read every loop, that
# is ≈ 260 kB/s, three times what a 921600-baud UART can carry.
READ_BYTES = 320


class _SocketPort:
    """A connected non-blocking socket with the port interface QueuedPort expects."""

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock

    def fileno(self) -> int:
        return self.sock.fileno()

    def write(self, data: bytes) -> int:
        return self.sock.send(data)

    def read(self, size: int) -> bytes:
        return self.sock.recv(size)

    def close(self) -> None:
        self.sock.close()


def _receive(port: QueuedPort) -> bytes | None:
    """What a connected stream holds now (b"" if nothing yet), None once the peer has hung up;
    ``OSError`` (a reset) is the caller's."""
    try:
        data = port.read(READ_BYTES)
    except (BlockingIOError, InterruptedError):
        return b""
    return data or None


def _queued_write(port: QueuedPort, data: bytes, stats: LinkStats, defer: bool = False) -> None:
    """Write one frame through the queue (``defer``: only queue it, for the link's next
    ``flush``), booking what went and what was dropped."""
    before = port.stats.dropped_writes
    port.defer(data) if defer else port.write(data)
    if port.stats.dropped_writes != before:
        stats.drops += 1
    else:
        stats.bytes_out += len(data)


class SerialLink:
    def __init__(self, url: LinkUrl) -> None:
        self.name = str(url)
        self._port = open_serial(url.host_or_path, url.number)     # a QueuedPort
        self.stats = LinkStats()
        self.defer_writes = False        # True: writes wait for flush() (the event loop's, once per wake-up)

    @property
    def queue(self):
        return self._port.stats

    def fileno(self) -> int | None:
        return self._port.fileno()

    def read(self, now_us: int = 0) -> bytes:
        try:
            data = self._port.read(READ_BYTES)
        except OSError as exc:
            self.stats.errors += 1
            self.stats.last_error = str(exc)
            return b""
        self.stats.bytes_in += len(data)
        return data

    def write(self, data: bytes, now_us: int = 0) -> None:
        try:
            _queued_write(self._port, data, self.stats, self.defer_writes)
        except OSError as exc:   # unplugged adapter (EIO)
            self.stats.drops += 1
            self.stats.errors += 1
            self.stats.last_error = str(exc)

    def flush(self, now_us: int = 0) -> None:
        """Send what :attr:`defer_writes` queued, in one write."""
        try:
            self._port.flush()
        except OSError as exc:
            self.stats.errors += 1
            self.stats.last_error = str(exc)

    def close(self) -> None:
        self._port.close()


class TcpLink:
    """TCP client (e.g. ArduPilot SITL's SERIAL1 on 5762); reconnects every second while down."""

    def __init__(self, url: LinkUrl) -> None:
        self.name = str(url)
        self._address = resolve(url, socket.SOCK_STREAM)
        self._sock: socket.socket | None = None
        self._port: QueuedPort | None = None
        self._connected = False
        self._retry_at_us = 0
        self.stats = LinkStats()
        self.defer_writes = False        # as SerialLink's
        self._connect(0)

    def _connect(self, now_us: int) -> None:
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._sock.setblocking(False)
        self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._port = QueuedPort(_SocketPort(self._sock))
        code = self._sock.connect_ex(self._address)
        self._connected = code == 0
        if code not in (0, errno.EINPROGRESS, errno.EALREADY):
            self._drop(now_us, OSError(code, errno.errorcode.get(code, str(code))))

    def _drop(self, now_us: int, exc: OSError) -> None:
        self.stats.errors += 1
        self.stats.last_error = str(exc)
        if self._sock is not None:
            self._sock.close()
        self._sock, self._port, self._connected = None, None, False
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
            data = _receive(self._port)
        except OSError as exc:
            self._drop(now_us, exc)
            return b""
        if data is None:
            self._drop(now_us, OSError(errno.ECONNRESET, "connection closed by peer"))
            return b""
        self.stats.bytes_in += len(data)
        return data

    def write(self, data: bytes, now_us: int = 0) -> None:
        if not self._ready(now_us):
            self.stats.drops += 1
            return
        try:
            _queued_write(self._port, data, self.stats, self.defer_writes)
        except OSError as exc:
            self._drop(now_us, exc)

    def flush(self, now_us: int = 0) -> None:
        if self._port is not None and self._connected:
            try:
                self._port.flush()
            except OSError as exc:
                self._drop(now_us, exc)

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()


class TcpServerLink:
    """``tcpin``: listen for a ground station; one client at a time (see the module docstring).

    ``fileno`` is None, so the runner polls it (the client socket changes on each connection).
    """

    def __init__(self, url: LinkUrl) -> None:
        self.name = str(url)
        self._server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._server.setblocking(False)
        try:
            self._server.bind(resolve(url, socket.SOCK_STREAM))
        except OSError as exc:
            self._server.close()
            raise OSError(exc.errno, f"link {url}: cannot listen: {exc.strerror}") from None
        self._server.listen(2)
        self._client: socket.socket | None = None
        self._port: QueuedPort | None = None
        self._heard_us = 0
        self.stats = LinkStats()
        self.defer_writes = False        # as SerialLink's

    @property
    def local_address(self) -> tuple[str, int]:
        return self._server.getsockname()

    @property
    def connected(self) -> bool:
        return self._client is not None

    def fileno(self) -> int | None:
        return None

    def _accept(self, now_us: int) -> None:
        try:
            sock, _ = self._server.accept()
        except (BlockingIOError, InterruptedError):
            return
        except OSError as exc:
            self.stats.errors += 1
            self.stats.last_error = str(exc)
            return
        if self._client is not None and now_us - self._heard_us <= PEER_TIMEOUT_US:
            self.stats.refused_peers += 1
            sock.close()
            return
        self._close_client()
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._client, self._port, self._heard_us = sock, QueuedPort(_SocketPort(sock)), now_us

    def _close_client(self) -> None:
        if self._client is not None:
            self._client.close()
        self._client, self._port = None, None

    def read(self, now_us: int = 0) -> bytes:
        self._accept(now_us)
        if self._port is None:
            return b""
        try:
            data = _receive(self._port)
        except OSError as exc:
            self.stats.errors += 1
            self.stats.last_error = str(exc)
            data = None
        if data is None:
            self._close_client()          # the GCS hung up (or the connection broke): wait for the next
            return b""
        self._heard_us = now_us
        self.stats.bytes_in += len(data)
        return data

    def write(self, data: bytes, now_us: int = 0) -> None:
        if self._port is None:
            self.stats.drops += 1         # nobody connected: nothing to send to
            return
        try:
            _queued_write(self._port, data, self.stats, self.defer_writes)
        except OSError as exc:
            self.stats.errors += 1
            self.stats.last_error = str(exc)
            self._close_client()

    def flush(self, now_us: int = 0) -> None:
        if self._port is not None:
            try:
                self._port.flush()
            except OSError as exc:
                self.stats.errors += 1
                self.stats.last_error = str(exc)
                self._close_client()

    def close(self) -> None:
        self._close_client()
        self._server.close()
