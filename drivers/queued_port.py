"""Writes to a serial port that never wait: what cannot go out at once is queued, up to a bound.

A UART that is not drained (an autopilot busy booting, a GPS adapter with flow control stuck)
must not stall the one event loop. pyserial's own ``write_timeout`` waits, and its
``write_timeout=0`` spins on EAGAIN, so the bytes go straight to the (non-blocking) file
descriptor. Each ``write`` is one unit (a MAVLink frame, an NMEA command): a unit that does not
fit in what is left of the bound is dropped whole and counted, so the far end never sees half a
frame spliced into the next. The queue is flushed on every ``write`` and ``read``.
"""

from __future__ import annotations

import os
from collections import deque
from dataclasses import dataclass

DEFAULT_QUEUE_BYTES = 4096      # ≈ 44 ms at 921600 baud, 0.7 s at 57600


@dataclass
class QueueStats:
    dropped_writes: int = 0
    dropped_bytes: int = 0
    queued_bytes: int = 0


class QueuedPort:
    """Wrap an open non-blocking port (``read``/``write``/``close``, ideally ``fileno``).

    ``OSError`` other than "would block" (EIO from an unplugged adapter) is raised to the caller,
    which owns the recovery (the GPS driver reopens, a link counts it).
    """

    def __init__(self, port, limit_bytes: int = DEFAULT_QUEUE_BYTES) -> None:
        if limit_bytes < 1:
            raise ValueError(f"queue limit {limit_bytes} bytes: expected at least 1")
        self._port = port
        self._limit = limit_bytes
        self._units: deque[memoryview] = deque()
        self.stats = QueueStats()
        fileno = getattr(port, "fileno", None)
        self._fd = fileno() if fileno is not None else None

    def _raw_write(self, data: memoryview) -> int:
        if self._fd is None:
            n = self._port.write(bytes(data))
            return len(data) if n is None else n
        try:
            return os.write(self._fd, data)
        except (BlockingIOError, InterruptedError):
            return 0

    def flush(self) -> None:
        """Send as much of the queue as the port takes now, in one write (one syscall per loop
        rather than one per frame: a pty or UART write costs ≈ 20–150 µs)."""
        units = self._units
        while units:
            data = units[0] if len(units) == 1 else memoryview(b"".join(units))
            n = self._raw_write(data)
            self.stats.queued_bytes -= n
            while units and n >= len(units[0]):
                n -= len(units.popleft())
            if units and n:
                units[0] = units[0][n:]        # the rest of a partly sent unit goes first next time
            if units:
                return

    def defer(self, data: bytes) -> int:
        """Queue ``data`` as one unit for the next :meth:`flush`; 0 if it does not fit (dropped)."""
        if self.stats.queued_bytes + len(data) > self._limit:
            self.stats.dropped_writes += 1
            self.stats.dropped_bytes += len(data)
            return 0
        self._units.append(memoryview(data))
        self.stats.queued_bytes += len(data)
        return len(data)

    def write(self, data: bytes) -> int:
        """Queue ``data`` as one unit and send what the port takes; 0 if it was dropped."""
        self.flush()
        if not self._units:
            n = self._raw_write(memoryview(data))
            if n == len(data):
                return n
            rest = memoryview(data)[n:]
        else:
            n, rest = 0, memoryview(data)
        if n == 0 and self.stats.queued_bytes + len(rest) > self._limit:
            self.stats.dropped_writes += 1
            self.stats.dropped_bytes += len(data)
            return 0
        self._units.append(rest)          # a partly sent unit is always kept: never half a frame
        self.stats.queued_bytes += len(rest)
        return len(data)

    def read(self, size: int) -> bytes:
        self.flush()
        return self._port.read(size)

    def fileno(self) -> int | None:
        return self._fd

    def close(self) -> None:
        """One last try to send the queue, then close; what is left is counted as dropped."""
        try:
            self.flush()
        except OSError:
            pass
        if self._units:
            self.stats.dropped_writes += len(self._units)
            self.stats.dropped_bytes += self.stats.queued_bytes
            self._units.clear()
            self.stats.queued_bytes = 0
        self._port.close()
