"""Locosys LS20031 GPS (MediaTek MT3339) on a UART: configuration and NMEA parsing.

A non-blocking state machine run by :meth:`Ls20031.poll` from the event loop:

1. ``baud``: for each boot baud (the receiver boots at 9600 bd and forgets settings on power
   loss), open the port there and send PMTK251 to raise it to the target baud.
2. ``config``: reopen at the target baud, send PMTK314 (GGA or GGA+RMC) and PMTK220 (rate), each
   waiting for its ``$PMTK001,<cmd>,3`` ack with a timeout and retries. A missing or negative
   ack is reported (:attr:`Ls20031.events`) and the driver goes on with what works.
3. ``running``: read what has arrived, parse, yield fixes. The GPS is passive: nothing is polled.

If the port vanishes (OSError, which includes pyserial's SerialException) the driver closes it,
backs off (0.25 s doubling to 1 s), reopens and resends the whole configuration.

Bad lines (no/incorrect checksum, junk, truncation) are dropped and counted; checksummed
sentences with implausible fields (:mod:`mavnav.drivers.nmea_fields`) too. No-fix sentences (GGA
quality 0, RMC status V) never produce a fix. GGA and the RMC/VTG of the same epoch are paired in
either order (:mod:`mavnav.drivers.gps_epoch`, which also says when a fix is emitted).
With ``configure=False`` the driver skips steps 1–2 and only reads (a receiver set up elsewhere,
or a recorded capture).

Fixes are quantised to GPS_RAW_INT's resolution (1e-7°, 1 mm, 1 cm/s, 0.01°), far below the
receiver's own (1e-4 arc-minute ≈ 0.2 m, 0.1 m, 0.01 kn), so a recorded fix replays to the
identical number.
"""

from __future__ import annotations

from collections import deque

import pynmea2

from mavnav.drivers import nmea
from mavnav.drivers.buses import SerialOpener, SerialPort
from mavnav.drivers.clock import Clock
from mavnav.drivers.gps_epoch import EpochAssembler, GpsStats
from mavnav.drivers.samples import GpsFix

__all__ = ["Ls20031", "GpsStats"]
BAUD_SWITCH_WAIT_US = 100_000          # let PMTK251 leave the UART before closing the port
BACKOFF_START_US, BACKOFF_MAX_US = 250_000, 1_000_000   # a reopen costs little: recover within ~1.5 s
ACK_FLAGS = {0: "invalid command", 1: "unsupported command", 2: "action failed", 3: "success"}


class Ls20031:
    """Driver for one LS20031 behind a serial opener (see :func:`mavnav.drivers.linux.serial_opener`)."""

    def __init__(self, opener: SerialOpener, clock: Clock, baud: int = 115200,
                 boot_bauds: tuple[int, ...] = (9600, 115200), rate_hz: int = 10, with_rmc: bool = True,
                 latency_ms: float = 100.0, ack_timeout_s: float = 1.0, ack_retries: int = 3,
                 configure: bool = True) -> None:
        self._open = opener
        self._clock = clock
        self.baud = baud
        self._boot_bauds = tuple(boot_bauds)
        self._commands = [nmea.pmtk_output(with_rmc), nmea.pmtk_rate(rate_hz)]
        self._latency_us = round(latency_ms * 1000)
        self._ack_timeout_us = round(ack_timeout_s * 1e6)
        self._ack_retries = ack_retries
        self.stats = GpsStats()
        self.events: deque[str] = deque(maxlen=32)   # for STATUSTEXT: acks, reconnects
        self._configure = configure
        self.state = "baud" if configure else "open"
        self.last_line_us: int | None = None
        self._port: SerialPort | None = None
        self._lines = nmea.LineBuffer()
        self._epochs = EpochAssembler(self.stats, self.events, self._latency_us, expect_velocity=with_rmc)
        self._baud_index = 0
        self._deadline_us = 0
        self._pending: list[bytes] = []
        self._tries = 0
        self._backoff_us = BACKOFF_START_US

    @property
    def bad_lines(self) -> int:
        """Every line dropped: unframed, bad checksum, unparsable or implausible."""
        return self.stats.bad_lines + self._lines.dropped + self.stats.implausible + self.stats.duplicates

    def close(self) -> None:
        if self._port is not None:
            try:
                self._port.close()
            except OSError:
                pass
            self._port = None

    # -- the state machine ----------------------------------------------------------------------
    def poll(self) -> list[GpsFix]:
        """Advance configuration, read what has arrived; returns the new fixes (often none)."""
        now = self._clock.now_us()
        try:
            if self.state == "backoff":
                if now >= self._deadline_us:
                    self.state, self._baud_index = ("baud" if self._configure else "open"), 0
                return []
            if self.state == "baud":
                self._step_baud(now)
                return []
            if self.state == "open":
                self._open_running()
            fixes = self._read_lines(now)
            if self.state == "config":
                self._step_config(now)
            return fixes
        except OSError as exc:
            self._lost(now, exc)
            return []

    def _step_baud(self, now: int) -> None:
        if self._port is not None and now < self._deadline_us:
            return
        self.close()
        if self._baud_index < len(self._boot_bauds):
            self._port = self._open(self._boot_bauds[self._baud_index])
            self._port.write(nmea.pmtk_baud(self.baud))
            self._baud_index += 1
            self._deadline_us = now + BAUD_SWITCH_WAIT_US
            return
        self._port = self._open(self.baud)
        self._lines.clear()
        self._epochs.reset()
        self.state, self._pending, self._tries = "config", list(self._commands), 0
        self._send_next(now)

    def _open_running(self) -> None:
        """Passive start: open at the target baud and read (nothing is sent)."""
        self._port = self._open(self.baud)
        self._lines.clear()
        self._epochs.reset()
        self.state = "running"

    def _send_next(self, now: int) -> None:
        if not self._pending:
            self.state = "running"
            self._backoff_us = BACKOFF_START_US
            return
        self._port.write(self._pending[0])
        self._tries += 1
        self._deadline_us = now + self._ack_timeout_us

    def _step_config(self, now: int) -> None:
        if self.state != "config" or now < self._deadline_us:
            return
        command = nmea.pmtk_command(self._pending[0])
        if self._tries <= self._ack_retries:
            self._send_next(now)
            return
        self.stats.missing_acks += 1
        self.events.append(f"GPS: no ack for PMTK{command} after {self._tries} tries")
        self._pending.pop(0)
        self._tries = 0
        self._send_next(now)

    def _on_ack(self, now: int, command: str, flag: int) -> None:
        self.stats.acks += 1
        if self.state != "config" or not self._pending or nmea.pmtk_command(self._pending[0]) != command:
            return
        if flag != 3:
            self.events.append(f"GPS: PMTK{command} refused ({ACK_FLAGS.get(flag, flag)})")
        self._pending.pop(0)
        self._tries = 0
        self._send_next(now)

    def _lost(self, now: int, exc: OSError) -> None:
        self.close()
        self.stats.reconnects += 1
        self.events.append(f"GPS: port lost ({exc}); retrying in {self._backoff_us / 1e6:.1f} s")
        self.state = "backoff"
        self._deadline_us = now + self._backoff_us
        self._backoff_us = min(2 * self._backoff_us, BACKOFF_MAX_US)

    # -- parsing ----------------------------------------------------------------------------------
    def _read_lines(self, now: int) -> list[GpsFix]:
        data = self._port.read(4096)
        fixes = []
        for line in self._lines.feed(data) if data else ():
            fixes += self._parse_line(line, now)
        return fixes + self._epochs.due(now)

    def _parse_line(self, line: str, now: int) -> list[GpsFix]:
        try:
            if line.startswith("$PMTK"):
                fields = nmea.parse_pmtk(line)
                self.stats.lines += 1
                self.last_line_us = now
                if fields[0] == "PMTK001" and len(fields) >= 3:
                    self._on_ack(now, fields[1], int(fields[2]))
                return []
            msg = nmea.parse(line)
        except (pynmea2.ParseError, ValueError, TypeError, IndexError, AttributeError):
            self.stats.bad_lines += 1
            return []
        self.stats.lines += 1
        self.last_line_us = now
        talker = getattr(msg, "talker", "")
        return self._epochs.feed(talker, msg.sentence_type, list(msg.data), now)
