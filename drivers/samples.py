"""Frozen sample types, stamped in integer µs from the injected clock at the time they are valid.

Units: SI, body FRD for the IMU (see estimator/conventions.py); degrees and metres MSL for GPS.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class ImuSample:
    """One ADIS16407 output set.

    Attributes
    ----------
    t_us : acquisition time, µs
    gyro_rad_s : body rate (x, y, z) FRD, rad/s
    accel_m_s2 : specific force (x, y, z) FRD, m/s² (≈ (0, 0, −9.81) level at rest)
    mag_gauss : magnetic field (x, y, z) FRD, gauss
    pressure_pa : barometric pressure, Pa
    temperature_c : internal temperature, °C
    supply_v : supply voltage, V
    alarm : the EA flag was set (DIAG_STAT read into ``diag_stat``)
    diag_stat : DIAG_STAT word when ``alarm``, else 0
    saturated : a gyro or accelerometer axis read at full scale (the true value may be larger)
    """

    t_us: int
    gyro_rad_s: tuple[float, float, float]
    accel_m_s2: tuple[float, float, float]
    mag_gauss: tuple[float, float, float]
    pressure_pa: float
    temperature_c: float
    supply_v: float
    alarm: bool = False
    diag_stat: int = 0
    saturated: bool = False


@dataclass(frozen=True, slots=True)
class GpsFix:
    """A valid position fix (no-fix sentences never make one).

    Attributes
    ----------
    t_us : time the fix is valid: receive time minus the configured latency, µs
    rx_t_us : time its sentence was received, µs
    utc_time : hhmmss.ss from the sentence
    lat_deg, lon_deg : WGS-84, degrees
    alt_msl_m : altitude above mean sea level, m (GGA)
    geoid_sep_m : geoid separation (ellipsoid − MSL), m; height = alt_msl_m + geoid_sep_m
    quality : GGA fix quality (1 GPS, 2 DGPS, ...)
    satellites : satellites used
    hdop : horizontal dilution of precision
    speed_m_s, course_deg : ground speed and true course from the RMC of the same epoch, or None
    h_acc_m, v_acc_m, speed_acc_m_s : the receiver's reported 1-σ accuracies (horizontal, vertical
        position, m; speed, m/s), or None (NMEA GGA/RMC report none: only logs carry them)
    """

    t_us: int
    rx_t_us: int
    utc_time: str
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    geoid_sep_m: float
    quality: int
    satellites: int
    hdop: float
    speed_m_s: float | None = None
    course_deg: float | None = None
    h_acc_m: float | None = None
    v_acc_m: float | None = None
    speed_acc_m_s: float | None = None

    @property
    def height_m(self) -> float:
        """Ellipsoidal (WGS-84) height, m, the datum of the geodetic → NED conversion."""
        return self.alt_msl_m + self.geoid_sep_m


@dataclass(frozen=True, slots=True)
class RangeSample:
    """One MB1242 reading.

    Attributes
    ----------
    t_us : time the range command was sent (the ranging happens right after it), µs
    range_m : distance, m (NaN when there is no reading)
    valid : inside 20–765 cm (or the configured limits) and read without a bus error
    raw_cm : the two bytes as read, cm (-1 after a bus error)
    error : why not valid ("", "out of range", "i2c: ...")
    """

    t_us: int
    range_m: float
    valid: bool
    raw_cm: int
    error: str = ""
