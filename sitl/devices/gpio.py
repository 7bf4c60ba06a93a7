"""A fake libgpiod line request (python ``gpiod`` v2's ``LineRequest``), at the gpiod boundary.

The fake ADIS16407 raises it on every latched sample, as the chip's DIO1 data-ready output does;
:class:`mavnav.drivers.linux.GpioDataReady` uses it exactly as it uses a real request: select on
``fd``, then ``read_edge_events()``. Strict like the kernel: reading with no event pending would
block the loop, so it is an error here.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from mavnav.drivers.buses import BusProtocolError


@dataclass(frozen=True)
class EdgeEvent:
    line_offset: int
    line_seqno: int
    timestamp_ns: int        # CLOCK_MONOTONIC, as the kernel stamps gpiod edge events by default


class FakeLineRequest:
    def __init__(self, clock, offset: int = 0) -> None:
        self._clock = clock
        self._stamps: list[int] = []
        self._r, self._w = os.pipe()
        os.set_blocking(self._r, False)
        os.set_blocking(self._w, False)
        self.offset = offset
        self.edges = 0
        self.overflows = 0          # edges the kernel's event buffer would have dropped
        self.released = False

    @property
    def fd(self) -> int:
        return self._r

    def rising_edge(self) -> None:
        self.edges += 1
        self._stamps.append(self._clock.now_us() * 1000)    # before the byte: the reader may be another thread
        try:
            os.write(self._w, b"\x01")
        except BlockingIOError:
            self._stamps.pop()
            self.overflows += 1

    def read_edge_events(self) -> list[EdgeEvent]:
        if self.released:
            raise BusProtocolError("gpiod: read_edge_events on a released request")
        try:
            data = os.read(self._r, 4096)
        except BlockingIOError:
            raise BusProtocolError("gpiod: read_edge_events with no event pending (it would block)") from None
        stamps, self._stamps = self._stamps[:len(data)], self._stamps[len(data):]
        return [EdgeEvent(self.offset, self.edges - len(data) + k + 1, t) for k, t in enumerate(stamps)]

    def release(self) -> None:
        if not self.released:
            self.released = True
            os.close(self._r)
            os.close(self._w)
