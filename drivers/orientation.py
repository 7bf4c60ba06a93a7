"""Sensor mounting: ArduPilot's board orientations (``AHRS_ORIENTATION``) as rotation matrices.

``imu.rotation`` names how the IMU board is turned relative to the vehicle's FRD body axes, in
ArduPilot's words (``NONE``, ``YAW_90``, ``ROLL_180``, ``ROLL_90_PITCH_180_YAW_90``, ...; the same
numbers and names as MAVLink's ``MAV_SENSOR_ORIENTATION``). A reading in the sensor's axes is
brought into the body frame by ``v_body = C_bs @ v_sensor`` with ``C_bs = Rz(yaw) Ry(pitch)
Rx(roll)``: ``YAW_90`` turns the sensor's x (forward on the board) into the body's y, i.e.
``(x, y, z) → (−y, x, z)``, exactly as ArduPilot's ``Vector3::rotate(ROTATION_YAW_90)``.
Multiples of 90° are exact permutations with signs (the matrix entries are snapped to 0/±1).
"""

from __future__ import annotations

import math
from dataclasses import replace

from mavnav.drivers.samples import ImuSample

Matrix3 = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]

# name: (roll, pitch, yaw) in degrees, in AHRS_ORIENTATION order (the index is the parameter value)
ROTATIONS_DEG: dict[str, tuple[float, float, float]] = {
    "NONE": (0, 0, 0), "YAW_45": (0, 0, 45), "YAW_90": (0, 0, 90), "YAW_135": (0, 0, 135),
    "YAW_180": (0, 0, 180), "YAW_225": (0, 0, 225), "YAW_270": (0, 0, 270), "YAW_315": (0, 0, 315),
    "ROLL_180": (180, 0, 0), "ROLL_180_YAW_45": (180, 0, 45), "ROLL_180_YAW_90": (180, 0, 90),
    "ROLL_180_YAW_135": (180, 0, 135), "PITCH_180": (0, 180, 0), "ROLL_180_YAW_225": (180, 0, 225),
    "ROLL_180_YAW_270": (180, 0, 270), "ROLL_180_YAW_315": (180, 0, 315), "ROLL_90": (90, 0, 0),
    "ROLL_90_YAW_45": (90, 0, 45), "ROLL_90_YAW_90": (90, 0, 90), "ROLL_90_YAW_135": (90, 0, 135),
    "ROLL_270": (270, 0, 0), "ROLL_270_YAW_45": (270, 0, 45), "ROLL_270_YAW_90": (270, 0, 90),
    "ROLL_270_YAW_135": (270, 0, 135), "PITCH_90": (0, 90, 0), "PITCH_270": (0, 270, 0),
    "PITCH_180_YAW_90": (0, 180, 90), "PITCH_180_YAW_270": (0, 180, 270), "ROLL_90_PITCH_90": (90, 90, 0),
    "ROLL_180_PITCH_90": (180, 90, 0), "ROLL_270_PITCH_90": (270, 90, 0), "ROLL_90_PITCH_180": (90, 180, 0),
    "ROLL_270_PITCH_180": (270, 180, 0), "ROLL_90_PITCH_270": (90, 270, 0), "ROLL_180_PITCH_270": (180, 270, 0),
    "ROLL_270_PITCH_270": (270, 270, 0), "ROLL_90_PITCH_180_YAW_90": (90, 180, 90),
    "ROLL_90_YAW_270": (90, 0, 270),
    "ROLL_90_PITCH_68_YAW_293": (90, 68.8, 293.3),   # ArduPilot's exact angles behind the rounded name
    "PITCH_315": (0, 315, 0), "ROLL_90_PITCH_315": (90, 315, 0),
}
ROTATION_NAMES = tuple(ROTATIONS_DEG)


def rotation_matrix(name: str) -> Matrix3:
    """``C_bs`` (sensor → body) for an ArduPilot rotation name; ``ValueError`` naming the choices."""
    try:
        roll, pitch, yaw = (math.radians(a) for a in ROTATIONS_DEG[name])
    except KeyError:
        raise ValueError(f"unknown IMU rotation {name!r}: expected one of {', '.join(ROTATION_NAMES)}") from None
    cr, sr, cp, sp, cy, sy = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw), \
        math.sin(yaw)
    rows = ((cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
            (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
            (-sp, cp * sr, cp * cr))
    # cos(90°) is 6e-17 in floating point: snap so right-angle mountings are exact sign permutations
    return tuple(tuple(float(round(v)) if abs(v - round(v)) < 1e-12 else v for v in row) for row in rows)


def rotate(c: Matrix3, v: tuple[float, float, float]) -> tuple[float, float, float]:
    """``c @ v`` for a 3-vector (plain floats: this runs three times per IMU sample)."""
    x, y, z = v
    return tuple(r0 * x + r1 * y + r2 * z for r0, r1, r2 in c)


def to_body(sample: ImuSample, c_bs: Matrix3) -> ImuSample:
    """The sample with gyro, accelerometer and magnetometer turned from the sensor's axes into the body's."""
    return replace(sample, gyro_rad_s=rotate(c_bs, sample.gyro_rad_s), accel_m_s2=rotate(c_bs, sample.accel_m_s2),
                   mag_gauss=rotate(c_bs, sample.mag_gauss))


def transpose(c: Matrix3) -> Matrix3:
    """The inverse rotation (body → sensor), for the simulator's rotated fake."""
    return tuple(zip(*c, strict=True))
