"""Decode and check the fields of GGA, RMC and VTG sentences (pure functions).

Layouts accepted: NMEA 0183 2.2 to 4.11, from any GNSS talker (``TALKERS``). RMC has 11 data
fields up to 2.2, 12 from 2.3 (the FAA mode indicator) and 13 from 4.10 (navigational status);
VTG has 8 fields up to 2.2 and 9 from 2.3 (mode). GGA has 14 in every version (the trailing
differential age and station may be empty; 12 are required).

Plausibility (a sentence that fails is :class:`Implausible`: the driver counts and drops it):

- latitude ``ddmm.mmmm`` with minutes < 60 and |lat| ≤ 90°, hemisphere ``N``/``S`` only;
  longitude ``dddmm.mmmm``, |lon| ≤ 180°, ``E``/``W`` only;
- UTC ``hhmmss[.sss]`` with h < 24, m < 60, s < 61 (a leap second);
- GGA fix quality a digit 0–8 (NMEA 4.11's list), satellites used 0–99 (two digits: GN sentences
  of multi-GNSS receivers count past 12), HDOP > 0, altitude −500…+10 000 m MSL, geoid
  separation within ±150 m (the geoid's undulation is within ±110 m);
- speed 0…1000 kn, course 0…360°.

What counts as a fix: GGA quality 1–5 (GPS, DGPS, PPS, RTK fixed, RTK float). 6 (dead
reckoning), 7 (manual input) and 8 (simulator) are not measurements: they are "no fix", as is an
empty position. Velocity is usable when RMC's status is ``A`` and, where the fields exist, its
mode is A/D/P/R/F (or empty) and its navigational status is not ``V``; VTG likewise by its mode.
Position fields of a no-fix sentence are not checked: receivers fill them with anything
(the MT3301 sends ``8960.000000,N`` before its first fix).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

KNOT_M_S = 1852.0 / 3600.0
# GPS, multi-GNSS, GLONASS, Galileo, BeiDou (2 ids), QZSS, NavIC
TALKERS = frozenset({"GP", "GN", "GL", "GA", "BD", "GB", "GQ", "GI"})
FIX_QUALITIES = frozenset(range(1, 6))
VELOCITY_MODES = frozenset("ADPRF")         # autonomous, differential, precise, RTK, float RTK
KNOWN_MODES = frozenset("ADEFMNPRS")
ALT_MIN_M, ALT_MAX_M = -500.0, 10_000.0
GEOID_SEP_MAX_M = 150.0
SPEED_MAX_KN = 1000.0


class Implausible(ValueError):
    """A checksummed sentence whose fields are malformed or out of range."""


@dataclass(frozen=True, slots=True)
class Gga:
    """GGA of one epoch. ``fix`` False: no position (quality 0/6–8 or empty fields)."""

    utc: str
    utc_s: float
    fix: bool
    quality: int
    lat_deg: float = math.nan
    lon_deg: float = math.nan
    satellites: int = 0
    hdop: float = 99.99
    alt_msl_m: float = math.nan
    geoid_sep_m: float = 0.0


@dataclass(frozen=True, slots=True)
class Velocity:
    """Ground speed and course of one epoch (RMC or VTG); ``valid`` False: the receiver says no."""

    valid: bool
    speed_m_s: float = math.nan
    course_deg: float | None = None


@dataclass(frozen=True, slots=True)
class Rmc:
    utc: str
    utc_s: float
    velocity: Velocity


def utc_seconds(field: str) -> float:
    """``hhmmss[.sss]`` → seconds of the day."""
    if len(field) < 6 or not field[:6].isdigit():
        raise Implausible(f"UTC {field!r}: expected hhmmss.sss")
    h, m = int(field[0:2]), int(field[2:4])
    s = _float(field[4:], "UTC seconds")
    if h > 23 or m > 59 or not 0 <= s < 61:
        raise Implausible(f"UTC {field!r}: out of range")
    return h * 3600 + m * 60 + s


def angle_deg(value: str, hemisphere: str, axis: str) -> float:
    """``ddmm.mmmm`` (latitude, ``axis`` 'lat') or ``dddmm.mmmm`` (longitude) with its hemisphere."""
    letters, limit = ("NS", 90.0) if axis == "lat" else ("EW", 180.0)
    if hemisphere not in (letters[0], letters[1]):
        raise Implausible(f"{axis} hemisphere {hemisphere!r}: expected {letters[0]} or {letters[1]}")
    v = _float(value, axis)
    degrees = math.floor(v / 100.0)
    minutes = v - 100.0 * degrees
    if v < 0 or minutes >= 60.0:
        raise Implausible(f"{axis} {value!r}: minutes must be 0–59.999")
    deg = degrees + minutes / 60.0
    if deg > limit:
        raise Implausible(f"{axis} {value!r}: beyond {limit:g}°")
    return -deg if hemisphere == letters[1] else deg


def decode_gga(data: list[str]) -> Gga:
    """GGA data fields (after the address) → :class:`Gga`, or :class:`Implausible`."""
    if len(data) < 12:
        raise Implausible(f"GGA with {len(data)} fields: expected 14")
    utc = data[0]
    utc_s = utc_seconds(utc)
    q = data[5]
    if len(q) != 1 or not q.isdigit() or int(q) > 8:
        raise Implausible(f"GGA fix quality {q!r}: expected 0–8")
    quality = int(q)
    sats = _int(data[6], "GGA satellites", 0, 99) if data[6] else 0
    if quality not in FIX_QUALITIES or not (data[1] and data[3] and data[8]):
        return Gga(utc, utc_s, False, quality, satellites=sats)
    lat = angle_deg(data[1], data[2], "lat")
    lon = angle_deg(data[3], data[4], "lon")
    hdop = _float(data[7], "GGA HDOP") if data[7] else 99.99
    if not 0 < hdop <= 99.99:
        raise Implausible(f"GGA HDOP {data[7]!r}: expected 0–99.99")
    alt = _float(data[8], "GGA altitude")
    if data[9] not in ("M", "") or not ALT_MIN_M <= alt <= ALT_MAX_M:
        raise Implausible(f"GGA altitude {data[8]!r} {data[9]!r}: expected {ALT_MIN_M:g}…{ALT_MAX_M:g} M")
    sep = _float(data[10], "GGA geoid separation") if data[10] else 0.0
    if abs(sep) > GEOID_SEP_MAX_M:
        raise Implausible(f"GGA geoid separation {data[10]!r}: expected within ±{GEOID_SEP_MAX_M:g} m")
    return Gga(utc, utc_s, True, quality, lat, lon, sats, hdop, alt, sep)


def decode_rmc(data: list[str]) -> Rmc:
    """RMC data fields (2.2: 11, 2.3: 12 with mode, 4.10+: 13 with nav status) → :class:`Rmc`."""
    if len(data) not in (11, 12, 13):
        raise Implausible(f"RMC with {len(data)} fields: expected 11 (2.2), 12 (2.3) or 13 (4.10)")
    utc = data[0]
    utc_s = utc_seconds(utc)
    mode = data[11] if len(data) >= 12 else "A"
    nav_status = data[12] if len(data) == 13 else ""
    if data[1] not in ("A", "V") or (mode and mode not in KNOWN_MODES) or nav_status not in ("", "S", "C", "U", "V"):
        raise Implausible(f"RMC status {data[1]!r} mode {mode!r} nav status {nav_status!r}")
    ok = data[1] == "A" and (mode == "" or mode in VELOCITY_MODES) and nav_status != "V" and data[6] != ""
    if not ok:
        return Rmc(utc, utc_s, Velocity(False))
    angle_deg(data[2], data[3], "lat")          # a valid RMC's position must be plausible too
    angle_deg(data[4], data[5], "lon")
    return Rmc(utc, utc_s, _velocity(data[6], data[7]))


def decode_vtg(data: list[str]) -> Velocity:
    """VTG data fields (``cog,T,cogm,M,sog,N,kph,K[,mode]``) → :class:`Velocity`."""
    if len(data) not in (8, 9) or data[1] not in ("T", "") or data[5] not in ("N", "") or data[7] not in ("K", ""):
        raise Implausible(f"VTG layout {','.join(data)!r}: expected cog,T,cogm,M,sog,N,kph,K[,mode]")
    mode = data[8] if len(data) == 9 else "A"
    if mode and mode not in KNOWN_MODES:
        raise Implausible(f"VTG mode {mode!r}")
    if mode and mode not in VELOCITY_MODES:
        return Velocity(False)
    if data[4]:
        return _velocity(data[4], data[0])
    if data[6]:
        kph = _float(data[6], "VTG speed km/h")
        return _velocity(str(kph / 1.852), data[0])
    return Velocity(False)


def _velocity(speed_kn: str, course: str) -> Velocity:
    speed = _float(speed_kn, "speed")
    if not 0 <= speed <= SPEED_MAX_KN:
        raise Implausible(f"speed {speed_kn!r} kn: expected 0–{SPEED_MAX_KN:g}")
    cog = None
    if course:
        cog = _float(course, "course")
        if not 0 <= cog <= 360:
            raise Implausible(f"course {course!r}: expected 0–360°")
    return Velocity(True, speed * KNOT_M_S, cog)


def _float(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise Implausible(f"{what} {text!r}: not a number") from None
    if not math.isfinite(value):
        raise Implausible(f"{what} {text!r}: not finite")
    return value


def _int(text: str, what: str, low: int, high: int) -> int:
    if not text.isdigit() or not low <= int(text) <= high:
        raise Implausible(f"{what} {text!r}: expected {low}–{high}")
    return int(text)
