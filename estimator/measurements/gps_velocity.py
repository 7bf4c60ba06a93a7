"""GPS horizontal velocity from RMC speed over ground and course: ``h(x) = [v_n, v_e]``, m/s.

RMC carries no vertical speed, so only north and east are observed. Not in the thesis (its ch. 5.1
names it as future work); model ``bias`` uses it. Noise: ``EKF_GPS_V_SIG``, or the receiver's
reported speed accuracy (u-blox sAcc) with PX4's floor ``EKF2_GPS_V_NOISE`` = 0.3 m/s. With the
antenna at ``offset_frd_m`` (a lever arm) it moves at ``v + C_bn(q) (ω × r)``, ω the body rate: the
last gyro reading ``gyro_rad_s`` less the gyro bias state (model ``bias``).
"""

from __future__ import annotations

import math

import numpy as np

from mavnav.estimator.lever_arm import rotated_arm
from mavnav.estimator.params import FilterParams
from mavnav.estimator.quaternion import quat_to_dcm
from mavnav.estimator.state import GYRO_BIAS, QUAT, VEL

NO_OFFSET = (0.0, 0.0, 0.0)


def velocity_from_rmc(speed_m_s: float, course_rad: float) -> np.ndarray:
    """North and east velocity from speed over ground and course over ground (true)."""
    return np.array([speed_m_s * math.cos(course_rad), speed_m_s * math.sin(course_rad)])


def is_linear(offset_frd_m=NO_OFFSET, gyro_rad_s=NO_OFFSET) -> bool:
    """``h(x) = H x`` with a constant H (the filter then caches H): only without a lever arm."""
    return not any(offset_frd_m)


def _arm_velocity(x: np.ndarray, offset_frd_m, gyro_rad_s):
    """``(C_bn(q) (ω × r), ∂/∂q, ∂/∂b_g)`` with ω = gyro − b_g (no bias states: ω = gyro)."""
    r = np.asarray(offset_frd_m, dtype=float)
    omega = np.asarray(gyro_rad_s, dtype=float) - (x[GYRO_BIAS] if len(x) > GYRO_BIAS.start else 0.0)
    arm, jac_q = rotated_arm(x[QUAT], np.cross(omega, r))
    skew_r = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
    return arm, jac_q, quat_to_dcm(x[QUAT]) @ skew_r      # ω × r = −[r]× ω and ∂ω/∂b_g = −I


def predict(x: np.ndarray, offset_frd_m=NO_OFFSET, gyro_rad_s=NO_OFFSET) -> np.ndarray:
    if not any(offset_frd_m):
        return x[VEL][:2].copy()
    return x[VEL][:2] + _arm_velocity(x, offset_frd_m, gyro_rad_s)[0][:2]


def jacobian(x: np.ndarray, n: int, offset_frd_m=NO_OFFSET, gyro_rad_s=NO_OFFSET) -> np.ndarray:
    H = np.zeros((2, n))
    H[0, 3] = H[1, 4] = 1.0
    if any(offset_frd_m):
        _, jac_q, jac_b = _arm_velocity(x, offset_frd_m, gyro_rad_s)
        H[:, QUAT] = jac_q[:2]
        if n > GYRO_BIAS.start:
            H[:, GYRO_BIAS] = jac_b[:2]
    return H


def noise(params: FilterParams) -> np.ndarray:
    return np.eye(2) * params.gps_vel_sigma_m_s ** 2


SPEED_ACC_FLOOR_M_S = 0.3


def noise_diag_from_accuracy(speed_acc_m_s: float | None) -> list[float] | None:
    """R's diagonal ((m/s)²) from a reported speed accuracy; None when there is none."""
    if speed_acc_m_s is None:
        return None
    s = max(speed_acc_m_s, SPEED_ACC_FLOOR_M_S)
    return [s * s, s * s]
