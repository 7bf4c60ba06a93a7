"""Plausibility of sensor samples before they reach the filter: pure functions, SI units.

A value outside these limits is not a measurement of anything that flies, whatever the sensor:
the limits are the filter's own (beyond the ADIS16407's full scale of ±350 °/s and ±18 g; ±16
gauss against its ±3.5) and the atmosphere's range, so a real reading is never refused here
(saturation is a separate matter).
The pipeline drops what fails and counts it in ``PipelineStats.rejected_inputs``; the filter's
``fuse_*`` functions refuse non-finite values again on their own.
"""

from __future__ import annotations

import math

import numpy as np

from mavnav.drivers.samples import GpsFix, ImuSample
from mavnav.estimator.input_checks import ACCEL_LIMIT_M_S2, GYRO_LIMIT_RAD_S

MAG_LIMIT_GAUSS = 16.0
# the Earth's field is 0.22–0.67 G everywhere (WMM); outside these a reading is not the Earth's
EARTH_FIELD_MIN_GAUSS, EARTH_FIELD_MAX_GAUSS = 0.1, 1.0
PRESSURE_MIN_PA = 1_000.0         # ≈ 31 km up
PRESSURE_MAX_PA = 120_000.0       # above any sea-level record (108.4 kPa)
GPS_ALT_MIN_M, GPS_ALT_MAX_M = -500.0, 10_000.0
GPS_SPEED_MAX_M_S = 600.0


def _within(values, limit: float) -> bool:
    return all(math.isfinite(v) and abs(v) <= limit for v in values)


def motion_ok(sample: ImuSample) -> bool:
    """Gyro and accelerometer finite and physically possible (what predict integrates).

    One chain of comparisons (NaN and ±inf fail every one): this runs at the sensor rate.
    """
    gx, gy, gz = sample.gyro_rad_s
    ax, ay, az = sample.accel_m_s2
    g, a = GYRO_LIMIT_RAD_S, ACCEL_LIMIT_M_S2
    return (-g <= gx <= g and -g <= gy <= g and -g <= gz <= g
            and -a <= ax <= a and -a <= ay <= a and -a <= az <= a)


def motion_ok_block(gyro_rad_s: np.ndarray, accel_m_s2: np.ndarray) -> bool:
    """:func:`motion_ok` of every row of (N, 3) gyro (rad/s) and accelerometer (m/s²) arrays
    (the same comparisons: NaN and ±inf fail them)."""
    g, a = GYRO_LIMIT_RAD_S, ACCEL_LIMIT_M_S2
    return bool(np.all((-g <= gyro_rad_s) & (gyro_rad_s <= g)) and np.all((-a <= accel_m_s2) & (accel_m_s2 <= a)))


def mag_ok(mag_gauss) -> bool:
    return _within(mag_gauss, MAG_LIMIT_GAUSS)


def mag_earthlike(mag_gauss) -> bool:
    """A finite reading whose magnitude could be the Earth's field (a dead or saturated compass,
    or a magnet beside it, is not)."""
    if not mag_ok(mag_gauss):
        return False
    return EARTH_FIELD_MIN_GAUSS <= math.sqrt(sum(v * v for v in mag_gauss)) <= EARTH_FIELD_MAX_GAUSS


def pressure_ok(pressure_pa: float) -> bool:
    """A pressure the ISA height formula can take (a negative one would make it complex)."""
    return isinstance(pressure_pa, (int, float)) and PRESSURE_MIN_PA <= pressure_pa <= PRESSURE_MAX_PA


def gps_problem(fix: GpsFix) -> str:
    """Why a fix cannot be a position on Earth, or "" if it can."""
    if not (math.isfinite(fix.lat_deg) and abs(fix.lat_deg) <= 90.0):
        return f"latitude {fix.lat_deg}"
    if not (math.isfinite(fix.lon_deg) and abs(fix.lon_deg) <= 180.0):
        return f"longitude {fix.lon_deg}"
    height = fix.alt_msl_m + fix.geoid_sep_m
    if not (math.isfinite(height) and GPS_ALT_MIN_M <= fix.alt_msl_m <= GPS_ALT_MAX_M):
        return f"altitude {fix.alt_msl_m} m"
    if fix.speed_m_s is not None and not (math.isfinite(fix.speed_m_s) and 0.0 <= fix.speed_m_s <= GPS_SPEED_MAX_M_S):
        return f"speed {fix.speed_m_s} m/s"
    if fix.course_deg is not None and not math.isfinite(fix.course_deg):
        return f"course {fix.course_deg}"
    return ""
