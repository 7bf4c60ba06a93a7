"""Fake LS20031 (MT3339): NMEA out at its configured rate and baud, PMTK commands in.

Boots like the real receiver: 9600 bd, 1 Hz, RMC/VTG/GGA/GSA each fix and GSV every fifth, and
sends each epoch in the MT3339's order, GGA first and RMC after it (``MTK_ORDER``). PMTK314 sets
each sentence's interval (0 off, N every Nth fix; -1 back to the defaults). Answers PMTK314 and
PMTK220 with ``$PMTK001,<cmd>,3`` (a bad checksum gets flag 0, an unknown command or a field out
of range flag 1); PMTK251 switches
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
# PMTK314's 19 fields (MTK NMEA manual): the sentences this fake can send, by field index
PMTK314_FIELDS = {0: "GLL", 1: "RMC", 2: "VTG", 3: "GGA", 4: "GSA", 5: "GSV", 17: "ZDA"}
# the MT3339's order inside an epoch, as in ../shared/data/nmea/mt3339.log (GGA, GSA, GSV, RMC,
# ZDA) and mtk-3301.log (VTG after RMC); where GLL goes is not in either capture (a guess)
MTK_ORDER = ("GGA", "GSA", "GSV", "RMC", "VTG", "GLL", "ZDA")
INTERVALS = frozenset("012345")
BOOT_OUTPUT = {"RMC": 1, "VTG": 1, "GGA": 1, "GSA": 1, "GSV": 5}   # PMTK314 default: 0,1,1,1,1,5,0,…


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


def epoch_sentences(t_us: int, fix: TrueFix, output: dict[str, int], epoch: int = 0) -> bytes:
    """The sentences of epoch number ``epoch`` at receiver time ``t_us``, in the MT3339's order.

    ``output`` maps a sentence to its PMTK314 interval (1: every fix, N: every Nth, 0: off).
    UTC is the time of day since start; the date is fixed (13 Dec 2016).
    """
    s = t_us / 1e6
    utc = f"{int(s // 3600) % 24:02d}{int(s // 60) % 60:02d}{s % 60:06.3f}"
    lat, ns = _lat(fix.lat_deg)
    lon, ew = _lon(fix.lon_deg)
    ok = fix.quality > 0
    mode = "N" if not ok else ("D" if fix.quality == 2 else "A")
    knots = f"{fix.speed_m_s * KNOTS_PER_M_S:.2f}"
    bodies = {
        "GGA": (f"GPGGA,{utc},{lat},{ns},{lon},{ew},{fix.quality},{fix.satellites:02d},{fix.hdop:.2f},"
                f"{fix.alt_msl_m:.1f},M,{fix.geoid_sep_m:.1f},M,," if ok else f"GPGGA,{utc},,,,,0,00,,,M,,M,,"),
        "GSA": _gsa(fix),
        "GSV": _gsv(fix),
        "RMC": (f"GPRMC,{utc},A,{lat},{ns},{lon},{ew},{knots},{fix.course_deg:.2f},131216,,,{mode}" if ok
                else f"GPRMC,{utc},V,,,,,0.00,0.00,131216,,,N"),
        "VTG": f"GPVTG,{fix.course_deg:.2f},T,,M,{knots},N,{fix.speed_m_s * 3.6:.2f},K,{mode}",
        "GLL": f"GPGLL,{lat},{ns},{lon},{ew},{utc},A,{mode}" if ok else f"GPGLL,,,,,{utc},V,N",
        "ZDA": f"GPZDA,{utc},13,12,2016,,",
    }
    out = []
    for name in MTK_ORDER:
        every = output.get(name, 0)
        if every and epoch % every == 0:
            out += bodies[name] if isinstance(bodies[name], list) else [bodies[name]]
    return b"".join(nmea.sentence(body) for body in out)


def format_epoch(t_us: int, fix: TrueFix, with_rmc: bool, defaults: bool) -> bytes:
    """One epoch as configured by the driver's PMTK314 (GGA, or GGA+RMC), or at boot defaults."""
    output = dict(BOOT_OUTPUT) if defaults else {"GGA": 1, "RMC": 1 if with_rmc else 0}
    return epoch_sentences(t_us, fix, output)


def _gsa(fix: TrueFix) -> str:
    used = [f"{prn:02d}" for prn in range(1, min(fix.satellites, 12) + 1)] if fix.quality > 0 else []
    prns = ",".join(used + [""] * (12 - len(used)))
    return f"GPGSA,A,{3 if fix.quality > 0 else 1},{prns},{fix.hdop * 1.6:.2f},{fix.hdop:.2f},{fix.hdop * 1.3:.2f}"


def _gsv(fix: TrueFix) -> list[str]:
    in_view = max(fix.satellites + 3, 1)
    sats = [f"{prn:02d},{(17 * prn) % 90:02d},{(41 * prn) % 360:03d},{30 + prn % 15:02d}"
            for prn in range(1, in_view + 1)]
    groups = [sats[k:k + 4] for k in range(0, len(sats), 4)]
    return [f"GPGSV,{len(groups)},{n},{in_view:02d}," + ",".join(g) for n, g in enumerate(groups, 1)]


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
        self.output = dict(BOOT_OUTPUT)          # sentence → interval in fixes, until PMTK314
        self._epoch = 0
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
        elif command == "314" and fields[1:] == ["-1"]:
            self.output = dict(BOOT_OUTPUT)
            self._reply("PMTK001,314,3")
        elif command == "314" and len(fields) == 20 and all(f in INTERVALS for f in fields[1:]):
            rates = [int(f) for f in fields[1:]]
            self.output = {name: rates[k] for k, name in PMTK314_FIELDS.items()}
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
                self._out += epoch_sentences(self._next_epoch_us, self.fix, self.output, self._epoch)
                self._epoch += 1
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
