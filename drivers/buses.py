"""The bus interfaces the drivers use: small Protocols holding only the methods called.

Real implementations are in :mod:`mavnav.drivers.linux` (spidev, smbus2, pyserial); the SITL fakes in
``sitl/devices`` implement the same Protocols at register level. Errors on the wire surface as
``OSError`` (an I2C NACK is ENXIO or EREMOTEIO; pyserial's SerialException is an OSError).
"""

from __future__ import annotations

from typing import Protocol


class BusProtocolError(RuntimeError):
    """A transaction no real device would accept (raised by the strict fakes)."""


class SpiBus(Protocol):
    """Full-duplex SPI with 16-bit frames; chip select is released between frames."""

    def transfer16(self, word: int) -> int:
        """Send one 16-bit frame MSB first and return the 16 bits clocked in meanwhile."""
        ...


class I2cBus(Protocol):
    """Raw I2C transactions (no register/command byte added by the bus)."""

    def write(self, address: int, data: bytes) -> None:
        """One write transaction to 7-bit ``address``; ``OSError`` on NACK."""
        ...

    def read(self, address: int, count: int) -> bytes:
        """One read transaction of ``count`` bytes from 7-bit ``address``; ``OSError`` on NACK."""
        ...


class SerialPort(Protocol):
    """An open serial port in non-blocking mode."""

    def read(self, size: int) -> bytes:
        """Up to ``size`` bytes that have arrived, possibly none; ``OSError`` if the port is gone."""
        ...

    def write(self, data: bytes) -> int | None:
        ...

    def close(self) -> None:
        ...


class SerialOpener(Protocol):
    """Opens (or reopens) one serial device at a baud rate; ``OSError`` if it is absent."""

    def __call__(self, baud: int) -> SerialPort: ...


class DataReadyLine(Protocol):
    """A sensor's data-ready output on a GPIO: readable (``fileno``) when an edge is pending."""

    def fileno(self) -> int: ...

    def drain(self) -> int:
        """Consume the pending edges (call only when readable) and return how many there were."""
        ...
