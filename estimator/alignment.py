"""Initial static alignment: roll and pitch from the accelerometer, yaw from the magnetometer."""

from __future__ import annotations

import math

import numpy as np

from mavnav.estimator.measurements.mag_yaw import yaw_from_magnetometer
from mavnav.estimator.quaternion import quat_from_euler


def level_from_accel(accel_frd_m_s2: np.ndarray) -> tuple[float, float]:
    """Roll and pitch (rad) from the mean specific force at rest, which is ``−R(q)ᵀ gⁿ``."""
    fx, fy, fz = (float(v) for v in accel_frd_m_s2)
    return math.atan2(-fy, -fz), math.atan2(fx, math.hypot(fy, fz))


def align(accel_frd_m_s2: np.ndarray, mag_frd: np.ndarray | None, declination_rad: float) -> np.ndarray:
    """Attitude quaternion from averaged static IMU readings (yaw 0 without a magnetometer)."""
    roll, pitch = level_from_accel(accel_frd_m_s2)
    yaw = 0.0 if mag_frd is None else yaw_from_magnetometer(mag_frd, roll, pitch, declination_rad)
    return quat_from_euler(roll, pitch, yaw)
