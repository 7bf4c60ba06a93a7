"""Fake LS20031 (MT3339): NMEA out at its configured rate and baud, PMTK commands in.

Boots like the real receiver: 9600 bd, 1 Hz, GGA/GSA/RMC/VTG. Answers PMTK314 and PMTK220 with
``$PMTK001,<cmd>,3`` (a bad checksum gets flag 0, an unknown command flag 1); PMTK251 switches
the baud without an ack. Bytes that arrive at the wrong baud are noise to it and it ignores
them; what it sends is noise to a host at the wrong baud. Output is limited by the baud
(10 bits a byte). :meth:`power_cycle` forgets everything, as the receiver does without backup
power. The fix comes from the caller (:meth:`set_fix`).

Two transports carry its bytes: :class:`FakeSerialLink` (in memory, the driver's SerialOpener)
and :class:`mavnav.sitl.devices.pty_link.PtyLink` (a real pty pair for pyserial).
"""

from __future__ import annotations

import errno
from dataclasses import dataclass

from mavnav.drivers import nmea
from mavnav.drivers.clock import Clock

BOOT_BAUD = 9600
OUTPUT_QUEUE_BYTES = 4096
KNOTS_PER_M_S = 3600.0 / 1852.0


@dataclass
class TrueFix:
    lat_deg: float = -22.0064
    lon_deg: float = -47.8972
    alt_msl_m: float = 856.0
    geoid_sep_m: float = -5.8
    speed_m_s: float = 0.0
    course_deg: float = 0.0
    quality: int = 1          # 0: no fix
    satellites: int = 9
    hdop: float = 0.9


def _lat(lat: float) -> tuple[str, str]:
    a = abs(lat)
    return f"{int(a):02d}{(a - int(a)) * 60:07.4f}", "N" if lat >= 0 else "S"


def _lon(lon: float) -> tuple[str, str]:
    a = abs(lon)
    return f"{int(a):03d}{(a - int(a)) * 60:07.4f}", "E" if lon >= 0 else "W"


def format_epoch(t_us: int, fix: TrueFix, with_rmc: bool, defaults: bool) -> bytes:
    """The sentences of one epoch at receiver time ``t_us`` (UTC = time of day since start)."""
    s = t_us / 1e6
    utc = f"{int(s // 3600) % 24:02d}{int(s // 60) % 60:02d}{s % 60:06.3f}"
    lat, ns = _lat(fix.lat_deg)
    lon, ew = _lon(fix.lon_deg)
    ok = fix.quality > 0
    out = []
    if with_rmc or defaults:
        speed = f"{fix.speed_m_s * KNOTS_PER_M_S:.2f}"
        out.append(f"GPRMC,{utc},{'A' if ok else 'V'},{lat if ok else ''},{ns if ok else ''},{lon if ok else ''},"
                   f"{ew if ok else ''},{speed if ok else ''},{fix.course_deg:.2f},131216,,,{'A' if ok else 'N'}")
    if ok:
        out.append(f"GPGGA,{utc},{lat},{ns},{lon},{ew},{fix.quality},{fix.satellites:02d},{fix.hdop:.2f},"
                   f"{fix.alt_msl_m:.1f},M,{fix.geoid_sep_m:.1f},M,,")
    else:
        out.append(f"GPGGA,{utc},,,,,0,00,99.99,,,,,,")
    if defaults:
        out.append("GPGSA,A,3,01,02,03,04,05,06,07,08,09,,,,1.5,0.9,1.2")
        out.append(f"GPVTG,{fix.course_deg:.2f},T,,M,{fix.speed_m_s * KNOTS_PER_M_S:.2f},N,"
                   f"{fix.speed_m_s * 3.6:.2f},K,A")
    return b"".join(nmea.sentence(body) for body in out)


def garble(data: bytes) -> bytes:
    """What bytes sent at one baud look like when read at another: framing noise."""
    return bytes((((b * 37) ^ 0xA5) & 0xFF) | 0x80 for b in data)


class FakeLs20031:
    def __init__(self, clock: Clock) -> None:
        self._clock = clock
        self.fix = TrueFix()
        self.received: list[bytes] = []          # every whole sentence it understood
        self.silent = False                      # fault: stops talking
        self.power_cycle()

    def power_cycle(self) -> None:
        self.baud = BOOT_BAUD
        self.interval_us = 1_000_000
        self.with_rmc = True
        self.defaults = True                     # GSA/VTG as at boot, until PMTK314
        self._next_epoch_us = self._clock.now_us() + self.interval_us
        self._out = bytearray()
        self._in = bytearray()
        self._budget_t_us = self._clock.now_us()

    def set_fix(self, fix: TrueFix) -> None:
        self.fix = fix

    # -- host → receiver --------------------------------------------------------------------------
    def receive(self, data: bytes, host_baud: int) -> None:
        if host_baud != self.baud:
            return                                # noise at the wrong baud
        self._in += data
        while (end := self._in.find(b"\n")) >= 0:
            line = bytes(self._in[:end]).strip()
            del self._in[:end + 1]
            if line.startswith(b"$PMTK"):
                self._command(line.decode("ascii", "replace"))

    def _command(self, line: str) -> None:
        try:
            fields = nmea.parse_pmtk(line)
        except ValueError:
            command = line[5:8]
            self._reply(f"PMTK001,{command},0")
            return
        command = fields[0][4:]
        self.received.append(line.encode())
        if command == "251" and len(fields) == 2 and fields[1].isdigit():
            self.baud = int(fields[1])            # no ack: it is already at the new baud
        elif command == "314" and len(fields) == 20:
            self.with_rmc, self.defaults = fields[2] == "1", False
            self._reply("PMTK001,314,3")
        elif command == "220" and len(fields) == 2 and fields[1].isdigit() and 100 <= int(fields[1]) <= 10000:
            self.interval_us = int(fields[1]) * 1000
            self._next_epoch_us = self._clock.now_us() + self.interval_us
            self._reply("PMTK001,220,3")
        else:
            self._reply(f"PMTK001,{command},1")

    def _reply(self, body: str) -> None:
        self._out += nmea.sentence(body)

    # -- receiver → host --------------------------------------------------------------------------
    def transmit(self, host_baud: int) -> bytes:
        """Bytes on the wire since the last call, as a host at ``host_baud`` reads them."""
        now = self._clock.now_us()
        while now >= self._next_epoch_us:
            if not self.silent:
                self._out += format_epoch(self._next_epoch_us, self.fix, self.with_rmc, self.defaults)
                del self._out[:-OUTPUT_QUEUE_BYTES]   # UART overrun: oldest bytes lost
            self._next_epoch_us += self.interval_us
        budget = int((now - self._budget_t_us) * self.baud / 10 / 1e6)
        if budget <= 0:
            return b""
        self._budget_t_us = now
        data = bytes(self._out[:budget])
        del self._out[:budget]
        return data if host_baud == self.baud else garble(data)


class FakeSerialLink:
    """In-memory serial line between a driver and the fake; also the driver's SerialOpener."""

    def __init__(self, device: FakeLs20031) -> None:
        self.device = device
        self.unplugged = False
        self.opens: list[int] = []

    def __call__(self, baud: int) -> _FakePort:
        if self.unplugged:
            raise OSError(errno.ENOENT, "fake GPS port: no such device")
        self.opens.append(baud)
        return _FakePort(self, baud)


class _FakePort:
    def __init__(self, link: FakeSerialLink, baud: int) -> None:
        self._link = link
        self.baudrate = baud
        self._rx = bytearray()
        self.closed = False

    def _check(self) -> None:
        if self.closed:
            raise OSError(errno.EBADF, "port closed")
        if self._link.unplugged:
            raise OSError(errno.EIO, "device reports readiness to read but returned no data")

    def read(self, size: int) -> bytes:
        self._check()
        self._rx += self._link.device.transmit(self.baudrate)
        data = bytes(self._rx[:size])
        del self._rx[:size]
        return data

    def write(self, data: bytes) -> int:
        self._check()
        self._link.device.receive(bytes(data), self.baudrate)
        return len(data)

    def close(self) -> None:
        self.closed = True
