"""One GPS epoch from its sentences: pair GGA (position) with RMC or VTG (velocity), in any order.

Receivers disagree on the order inside an epoch. MediaTek (the LS20031's MT3339, also the MT3329
and MT3301 captures in ``../shared/data/nmea/``) sends GGA, GSA, GSV, then RMC (and VTG after
it); u-blox and others send RMC first. A fix is made from the GGA (it alone has the fix quality,
satellites and altitude) and carries the speed and course of the same epoch's RMC or VTG.

When the fix is emitted (the latency/correctness choice):

- velocity already here (RMC came first): the fix goes out at its GGA, at once;
- otherwise, if this receiver sends a velocity sentence after its GGA (learnt from the stream;
  assumed at start when the driver configured RMC), the GGA waits for it: the fix goes out when
  the RMC/VTG of the same epoch arrives — a few ms later at 115200 bd with GGA+RMC configured,
  one line — or, at the latest, when the next epoch's first sentence or ``GGA_WAIT_US`` comes
  (then without velocity);
- a receiver that sends no velocity (GGA only) costs no wait: after two epochs without one the
  GGA is emitted as it arrives, and a velocity sentence seen after a GGA turns the wait back on.

The fix is stamped from its GGA's arrival either way (``t_us`` = GGA arrival − latency), so
waiting for the RMC changes when the fix is handed over, never the time it describes. Waiting
rather than emitting position first and velocity later keeps one sample per epoch for the
pipeline, the recorder and GPS_RAW_INT.

Sessions: UTC must not go back within a session (a day wrap, 23:59:59 → 00:00:00, is forward:
anything less than 12 h ahead is). A sentence whose UTC is older than the epoch is implausible;
``BACKWARDS_RESYNC`` such sentences in a row mean the receiver restarted its clock, and the
driver starts a new session at the new time (reported in ``events``). A second GGA of the same
UTC (two talkers, or a repeat) is dropped as a duplicate.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from mavnav.drivers import nmea_fields as fields
from mavnav.drivers.nmea_fields import Gga, Implausible, Velocity
from mavnav.drivers.samples import GpsFix

GGA_WAIT_US = 250_000
BACKWARDS_RESYNC = 5
HALF_DAY_S = 43_200.0
DAY_S = 86_400.0
MISSES_BEFORE_NO_WAIT = 2
TIMED_SENTENCES = {"ZDA": 0, "GLL": 4, "GNS": 0, "GST": 0, "GBS": 0}   # sentence → index of its UTC field


@dataclass
class GpsStats:
    lines: int = 0
    bad_lines: int = 0          # no or wrong checksum, unparsable
    implausible: int = 0        # checksummed but a field is malformed or out of range (nmea_fields)
    duplicates: int = 0         # a second GGA for the same epoch
    no_fix: int = 0
    fixes: int = 0
    fixes_with_velocity: int = 0
    velocity_missing: int = 0   # a GGA waited for its RMC/VTG and went out without
    acks: int = 0
    missing_acks: int = 0
    reconnects: int = 0


class EpochAssembler:
    """Turns decoded sentences of one receiver into :class:`GpsFix` samples (no I/O, no clock)."""

    def __init__(self, stats: GpsStats, events: deque, latency_us: int, expect_velocity: bool = True,
                 wait_us: int = GGA_WAIT_US) -> None:
        self.stats = stats
        self.events = events
        self._latency_us = latency_us
        self._expect_initially = expect_velocity
        self._wait_us = wait_us
        self.last_error = ""
        self.reset()

    def reset(self) -> None:
        """A new session (the port was reopened): forget the epoch and the UTC history."""
        self.expect_velocity = self._expect_initially
        self._epoch_utc: float | None = None
        self._backwards = 0
        self._misses = 0
        self._start_epoch()

    def _start_epoch(self) -> None:
        self._pending: tuple[Gga, int] | None = None
        self._gga_seen = False
        self._velocity_seen = False
        self._held: Velocity | None = None

    # -- input -------------------------------------------------------------------------------------
    def feed(self, talker: str, kind: str, data: list[str], rx_us: int) -> list[GpsFix]:
        """One checksummed sentence (talker ``GN``, type ``GGA``, its data fields) received at ``rx_us``."""
        if kind not in ("GGA", "RMC", "VTG") and kind not in TIMED_SENTENCES:
            return []
        try:
            if talker not in fields.TALKERS:
                raise Implausible(f"talker {talker!r}: not a GNSS receiver")
            if kind == "GGA":
                return self._on_gga(fields.decode_gga(data), rx_us)
            if kind == "RMC":
                rmc = fields.decode_rmc(data)
                out = self._epoch(rmc.utc_s)
                return out + self._on_velocity(rmc.velocity) if out is not None else []
            if kind == "VTG":
                velocity = fields.decode_vtg(data)       # no UTC: it belongs to the current epoch
                return self._on_velocity(velocity) if self._epoch_utc is not None else []
            index = TIMED_SENTENCES[kind]
            if len(data) <= index or not data[index]:
                return []
            return self._epoch(fields.utc_seconds(data[index])) or []
        except Implausible as exc:
            self.stats.implausible += 1
            self.last_error = f"{talker}{kind}: {exc}"
            return []

    def due(self, now_us: int) -> list[GpsFix]:
        """A GGA that waited ``GGA_WAIT_US`` for its velocity goes out without it."""
        if self._pending is not None and now_us - self._pending[1] >= self._wait_us:
            return [self._emit_without_velocity()]
        return []

    # -- epochs ------------------------------------------------------------------------------------
    def _epoch(self, utc_s: float) -> list[GpsFix] | None:
        """Place a sentence of time ``utc_s``: [] or the closed epoch's fix; None if it went back."""
        if self._epoch_utc is None:
            self._epoch_utc = utc_s
            return []
        ahead = (utc_s - self._epoch_utc) % DAY_S
        if ahead == 0.0:
            self._backwards = 0
            return []
        if ahead >= HALF_DAY_S:
            self._backwards += 1
            if self._backwards < BACKWARDS_RESYNC:
                raise Implausible(f"UTC {utc_s:.3f} s is before the epoch at {self._epoch_utc:.3f} s")
            self.events.append(f"GPS: UTC went back {DAY_S - ahead:.0f} s; new session")
        self._backwards = 0
        out = [self._emit_without_velocity()] if self._pending is not None else []
        self._epoch_utc = utc_s
        self._start_epoch()
        return out

    def _on_gga(self, gga: Gga, rx_us: int) -> list[GpsFix]:
        out = self._epoch(gga.utc_s)
        if out is None:
            return []
        if not gga.fix:
            self.stats.no_fix += 1
            return out
        if self._gga_seen:
            self.stats.duplicates += 1
            return out
        self._gga_seen = True
        if self._velocity_seen:
            return out + [self._fix(gga, rx_us, self._held)]
        if self.expect_velocity:
            self._pending = (gga, rx_us)
            return out
        return out + [self._fix(gga, rx_us, None)]

    def _on_velocity(self, velocity: Velocity) -> list[GpsFix]:
        held = velocity if velocity.valid else None
        if self._pending is not None:                 # GGA first (MediaTek): the epoch is complete
            gga, rx_us = self._pending
            self._misses = 0
            return [self._fix(gga, rx_us, held)]
        if self._gga_seen:                            # its GGA already went out: wait next time
            self.expect_velocity, self._misses = True, 0
            return []
        self._velocity_seen = True                    # RMC first (u-blox): keep it for the GGA
        if self._held is None:
            self._held = held
        return []

    def _emit_without_velocity(self) -> GpsFix:
        gga, rx_us = self._pending
        self.stats.velocity_missing += 1
        self._misses += 1
        if self._misses >= MISSES_BEFORE_NO_WAIT:
            self.expect_velocity = False
        return self._fix(gga, rx_us, None)

    def _fix(self, gga: Gga, rx_us: int, velocity: Velocity | None) -> GpsFix:
        self._pending = None
        self.stats.fixes += 1
        speed = course = None
        if velocity is not None:
            self.stats.fixes_with_velocity += 1
            speed = _grid(velocity.speed_m_s, 100)
            course = None if velocity.course_deg is None else (round(velocity.course_deg * 100) % 36000) / 100
        return GpsFix(
            t_us=rx_us - self._latency_us, rx_t_us=rx_us, utc_time=gga.utc,
            lat_deg=_grid(gga.lat_deg, 1e7), lon_deg=_grid(gga.lon_deg, 1e7),
            alt_msl_m=_grid(gga.alt_msl_m, 1000), geoid_sep_m=_grid(gga.geoid_sep_m, 1000),
            quality=gga.quality, satellites=gga.satellites, hdop=_grid(gga.hdop, 100),
            speed_m_s=speed, course_deg=course,
        )


def _grid(value: float, per_unit: float) -> float:
    """``value`` rounded to 1/per_unit (GPS_RAW_INT's resolution for that field)."""
    return round(float(value) * per_unit) / per_unit
