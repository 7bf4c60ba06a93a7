"""The real Linux devices: the only module that imports spidev, smbus2, serial and gpiod.

Each opener turns a missing or forbidden device into one :class:`DeviceError` naming the path and
the likely cause, so a user on a fresh Odroid sees what to fix.
"""

from __future__ import annotations

import errno
import os

from mavnav.drivers.queued_port import QueuedPort

DEFAULT_STALL_US = 10     # ADIS16407 tSTALL ≥ 9 µs between frames in normal mode


class DeviceError(OSError):
    """A device could not be opened; ``str()`` says which and why."""


_HINTS = {
    "spi": ("SPI not enabled: load the spidev overlay (Odroid-XU4: spidev on SPI_1) or check the bus number",
            "add the user to the group that owns it (often 'spi'), or fix the udev rule"),
    "i2c": ("I2C not enabled or wrong bus: modprobe i2c-dev, check /dev/i2c-*",
            "add the user to group 'i2c'"),
    "gpio": ("no such GPIO chip: check /dev/gpiochip* (gpiodetect lists them)",
             "add the user to the group that owns /dev/gpiochip* (often 'gpio'), or fix the udev rule"),
    "serial": ("no such tty: check the UART name (XU4: /dev/ttySAC0) or that the USB adapter is plugged in",
               "add the user to group 'dialout'"),
}


def _device_error(kind: str, path: str, exc: OSError) -> DeviceError:
    missing, forbidden = _HINTS[kind]
    if exc.errno == errno.ENOENT or isinstance(exc, FileNotFoundError):
        return DeviceError(exc.errno, f"{path}: not found ({missing})")
    if exc.errno in (errno.EACCES, errno.EPERM) or isinstance(exc, PermissionError):
        return DeviceError(exc.errno, f"{path}: permission denied ({forbidden})")
    return DeviceError(exc.errno, f"{path}: cannot open: {exc}")


def _spidev_numbers(path: str) -> tuple[int, int]:
    name = os.path.basename(path)
    if not name.startswith("spidev") or "." not in name:
        raise DeviceError(errno.EINVAL, f"{path}: expected /dev/spidevB.C")
    bus, cs = name[len("spidev"):].split(".", 1)
    return int(bus), int(cs)


class LinuxSpi:
    """spidev in mode 3, one ``xfer2`` per 16-bit frame so CS is released between frames."""

    def __init__(self, path: str, speed_hz: int, mode: int = 3, stall_us: int = DEFAULT_STALL_US) -> None:
        import spidev

        bus, cs = _spidev_numbers(path)
        if not os.path.exists(path):
            raise _device_error("spi", path, FileNotFoundError(errno.ENOENT, path))
        self._dev = spidev.SpiDev()
        try:
            self._dev.open(bus, cs)
        except OSError as exc:
            raise _device_error("spi", path, exc) from None
        self._dev.mode = mode
        self._dev.max_speed_hz = speed_hz
        self._dev.bits_per_word = 8
        self._speed_hz = speed_hz
        self._stall_us = stall_us

    def transfer16(self, word: int) -> int:
        hi, lo = self._dev.xfer2([(word >> 8) & 0xFF, word & 0xFF], self._speed_hz, self._stall_us)
        return (hi << 8) | lo

    def close(self) -> None:
        self._dev.close()


class LinuxI2c:
    """smbus2 raw transactions: ``i2c_rdwr`` with one write or one read message."""

    def __init__(self, path: str) -> None:
        from smbus2 import SMBus

        try:
            self._bus = SMBus(path)
        except OSError as exc:
            raise _device_error("i2c", path, exc) from None

    def write(self, address: int, data: bytes) -> None:
        from smbus2 import i2c_msg

        self._bus.i2c_rdwr(i2c_msg.write(address, data))

    def read(self, address: int, count: int) -> bytes:
        from smbus2 import i2c_msg

        msg = i2c_msg.read(address, count)
        self._bus.i2c_rdwr(msg)
        return bytes(msg)

    def close(self) -> None:
        self._bus.close()


def open_serial(path: str, baud: int):
    """A pyserial port in non-blocking mode (timeout 0), 8N1, no flow control.

    Writes go through :class:`mavnav.drivers.queued_port.QueuedPort` (never wait: queued up to a
    bound, then dropped and counted); pyserial's write_timeout would stall the event loop."""
    import serial

    try:
        return QueuedPort(serial.Serial(path, baud, timeout=0, write_timeout=0))
    except serial.SerialException as exc:
        inner = exc.args[0] if exc.args and isinstance(exc.args[0], int) else exc.errno
        if inner is None and "No such file" in str(exc):
            inner = errno.ENOENT
        if inner is None and "Permission denied" in str(exc):
            inner = errno.EACCES
        raise _device_error("serial", path, OSError(inner, str(exc))) from None


def serial_opener(path: str):
    """A :class:`mavnav.drivers.buses.SerialOpener` for ``path`` (reopened at each baud change)."""

    def open_at(baud: int):
        return open_serial(path, baud)

    return open_at


class GpioDataReady:
    """A data-ready line through libgpiod (python ``gpiod`` ≥ 2: a line request with rising-edge
    detection). The kernel queues each edge with a timestamp; the event loop selects on the
    request's fd, and :meth:`drain` reads the queued edges (never blocking: only when readable).

    ``request`` is a ``gpiod.LineRequest`` (see :func:`open_data_ready`) or anything with its
    ``fd``, ``read_edge_events()`` and ``release()`` (the SITL fake).
    """

    def __init__(self, request) -> None:
        self._request = request
        self.first_edge_us = 0      # kernel stamp (CLOCK_MONOTONIC) of the oldest edge of the last drain

    def fileno(self) -> int:
        return self._request.fd

    def drain(self) -> int:
        events = self._request.read_edge_events()
        if events:
            self.first_edge_us = events[0].timestamp_ns // 1000
        return len(events)

    def close(self) -> None:
        self._request.release()


def parse_gpio(spec: str) -> tuple[str, int]:
    """``"/dev/gpiochip0:17"`` → (chip path, line offset)."""
    path, sep, offset = spec.rpartition(":")
    if not sep or not path or not offset.isdigit():
        raise DeviceError(errno.EINVAL, f"{spec}: expected /dev/gpiochipN:LINE (e.g. /dev/gpiochip0:17)")
    return path, int(offset)


def open_data_ready(spec: str, consumer: str = "mavnav-imu-drdy") -> GpioDataReady:
    """Request ``spec`` (``/dev/gpiochipN:LINE``) as an input with rising-edge events."""
    path, offset = parse_gpio(spec)
    try:
        import gpiod
        from gpiod.line import Direction, Edge
    except ImportError:
        raise DeviceError(errno.ENOPKG, f"{spec}: the python gpiod package is missing (pip install 'mavnav[gpio]')"
                          ) from None
    if not os.path.exists(path):
        raise _device_error("gpio", path, FileNotFoundError(errno.ENOENT, path))
    try:
        request = gpiod.request_lines(path, consumer=consumer, config={
            offset: gpiod.LineSettings(direction=Direction.INPUT, edge_detection=Edge.RISING)})
    except OSError as exc:
        raise _device_error("gpio", path, exc) from None
    return GpioDataReady(request)
