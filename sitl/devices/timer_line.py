"""A fake gpiod line request whose edges come from the kernel's clock, not from a Python thread.

:class:`TimerLineRequest` is the ADIS16407's DIO1 line in ``mavnav sitl --realtime``: a Linux
timerfd on CLOCK_MONOTONIC, armed at the chip's first sample and re-firing every sample period, so
its fd turns readable when the chip latches a sample whatever any Python thread is doing (a real
chip raises DIO1 on its own oscillator; a producer thread in our process would share the GIL with
the bridge and be late exactly when the bridge is). Reading it gives one :class:`EdgeEvent` per
expiry, stamped with the edge's own time (``start + n·period``, what the kernel's edge stamp
would say), and — like the kernel's per-request event buffer (16 events per line by default) —
only the newest ``EVENT_BUFFER`` of them after a long stall; the older ones are counted in
``overflows``. Strict as :class:`mavnav.sitl.devices.gpio.FakeLineRequest`.

Python 3.10/3.11 have no ``os.timerfd_create`` (3.13), so libc is called through ctypes.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import struct

from mavnav.drivers.buses import BusProtocolError
from mavnav.sitl.devices.gpio import EdgeEvent

CLOCK_MONOTONIC = 1
TFD_NONBLOCK = 0o4000
TFD_CLOEXEC = 0o2000000
TFD_TIMER_ABSTIME = 1
EVENT_BUFFER = 16          # gpiolib-cdev's default event_buffer_size for one line


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


class _Itimerspec(ctypes.Structure):
    _fields_ = [("it_interval", _Timespec), ("it_value", _Timespec)]


def _libc():
    libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    libc.timerfd_create.argtypes = (ctypes.c_int, ctypes.c_int)
    libc.timerfd_settime.argtypes = (ctypes.c_int, ctypes.c_int, ctypes.POINTER(_Itimerspec),
                                     ctypes.POINTER(_Itimerspec))
    return libc


def _timespec(ns: int) -> _Timespec:
    return _Timespec(ns // 1_000_000_000, ns % 1_000_000_000)


class TimerLineRequest:
    """DIO1 as a timerfd: silent until :meth:`arm` (the chip's first sample), then one edge per period."""

    def __init__(self, offset: int = 0) -> None:
        self._libc = _libc()
        fd = self._libc.timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC)
        if fd < 0:
            raise OSError(ctypes.get_errno(), "timerfd_create")
        self._fd = fd
        self.start_ns, self.period_ns = 0, 0
        self.offset = offset
        self.edges = 0              # edges read so far
        self.overflows = 0          # edges the kernel's event buffer would have dropped
        self.released = False

    def arm(self, start_ns: int, period_ns: int) -> None:
        """First edge at ``start_ns`` (CLOCK_MONOTONIC, ns), then every ``period_ns``."""
        if period_ns <= 0:
            raise ValueError(f"period {period_ns} ns: must be > 0")
        spec = _Itimerspec(_timespec(period_ns), _timespec(start_ns))
        if self._libc.timerfd_settime(self._fd, TFD_TIMER_ABSTIME, ctypes.byref(spec), None) != 0:
            raise OSError(ctypes.get_errno(), "timerfd_settime")
        self.start_ns, self.period_ns = start_ns, period_ns
        self.edges = 0

    @property
    def fd(self) -> int:
        return self._fd

    def read_edge_events(self) -> list[EdgeEvent]:
        if self.released:
            raise BusProtocolError("gpiod: read_edge_events on a released request")
        try:
            count = struct.unpack("=Q", os.read(self._fd, 8))[0]
        except BlockingIOError:
            raise BusProtocolError("gpiod: read_edge_events with no event pending (it would block)") from None
        first = self.edges          # edge n (0-based) happened at start + n·period
        self.edges += count
        kept = min(count, EVENT_BUFFER)
        self.overflows += count - kept
        return [EdgeEvent(self.offset, n + 1, self.start_ns + n * self.period_ns)
                for n in range(first + count - kept, first + count)]

    def release(self) -> None:
        if not self.released:
            self.released = True
            os.close(self._fd)
