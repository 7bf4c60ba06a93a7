"""Register-level fake MB1242 implementing :class:`mavnav.drivers.buses.I2cBus`.

A write of 0x51 starts ranging; the result is ready ``ranging_us`` later. While ranging it NACKs
every transaction (OSError EREMOTEIO, as on the Odroid's I2C controller; ENXIO on others). A
transaction to another address NACKs (no device there). Strict: an unknown command, or a read
before any range command, raises BusProtocolError. The address-change sequence 0xAA 0xA5 <addr>
is implemented, with the sensor's refusals. The distance comes from the caller (:meth:`set_range`).
"""

from __future__ import annotations

import errno
import math
import random

from mavnav.drivers.buses import BusProtocolError
from mavnav.drivers.clock import Clock
from mavnav.drivers.mb1242 import ADDRESS_UNLOCK, INVALID_ADDRESSES_8BIT, RANGE_COMMAND

RANGING_US = 70_000     # the sensor is busy ~70 ms; the driver waits ≥ 80 ms


class FakeMb1242:
    def __init__(self, clock: Clock, address: int = 0x70, nack_errno: int = errno.EREMOTEIO, seed: int = 0) -> None:
        self._clock = clock
        self.address = address
        self._nack_errno = nack_errno
        self._range_m = 1.0
        self._busy_until_us: int | None = None
        self._result_cm: int | None = None
        self.fail_next = 0          # inject bus errors on the next N transactions
        self.force_raw_cm: int | None = None   # report this raw value (fault tests: 0, 900...)
        self.fail_probability = 0.0            # fault injection: this share of transactions NACK
        self._rng = random.Random(seed)
        self.transactions = 0

    def set_range(self, range_m: float) -> None:
        """The true distance the next ranging measures (NaN: no echo → the 765 cm ceiling)."""
        self._range_m = range_m

    def _nack(self, why: str) -> OSError:
        return OSError(self._nack_errno, f"{why} ({errno.errorcode.get(self._nack_errno, self._nack_errno)})")

    def _check(self, address: int) -> None:
        self.transactions += 1
        if address != self.address:
            raise OSError(errno.ENXIO, f"no device at {address:#04x}")
        if self.fail_next > 0 or (self.fail_probability and self._rng.random() < self.fail_probability):
            self.fail_next = max(0, self.fail_next - 1)
            raise self._nack("injected bus error")
        if self._busy_until_us is not None and self._clock.now_us() < self._busy_until_us:
            raise self._nack("MB1242 busy ranging")

    def write(self, address: int, data: bytes) -> None:
        self._check(address)
        data = bytes(data)
        if data == bytes([RANGE_COMMAND]):
            r = self._range_m
            self._result_cm = 765 if math.isnan(r) else max(20, min(765, round(r * 100)))
            if self.force_raw_cm is not None:
                self._result_cm = self.force_raw_cm
            self._busy_until_us = self._clock.now_us() + RANGING_US
            return
        if len(data) == 3 and tuple(data[:2]) == ADDRESS_UNLOCK:
            new = data[2]
            if new % 2 == 0 and new not in INVALID_ADDRESSES_8BIT:
                self.address = new >> 1
            return
        raise BusProtocolError(f"MB1242: unknown command {data.hex()}")

    def read(self, address: int, count: int) -> bytes:
        self._check(address)
        if count != 2:
            raise BusProtocolError(f"MB1242: read of {count} bytes; the result is 2 bytes")
        if self._result_cm is None:
            raise BusProtocolError("MB1242: read before any range command")
        return bytes([self._result_cm >> 8, self._result_cm & 0xFF])
