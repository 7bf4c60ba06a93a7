"""GPS horizontal velocity from RMC speed over ground and course: ``h(x) = [v_n, v_e]``, m/s.

RMC carries no vertical speed, so only north and east are observed. Not in the thesis (its ch. 5.1
names it as future work); model ``bias`` uses it. Noise: ``EKF_GPS_V_SIG``, or the receiver's
reported speed accuracy (u-blox sAcc) with PX4's floor ``EKF2_GPS_V_NOISE`` = 0.3 m/s.
"""

from __future__ import annotations

import math

import numpy as np

from mavnav.estimator.params import FilterParams
from mavnav.estimator.state import VEL


def velocity_from_rmc(speed_m_s: float, course_rad: float) -> np.ndarray:
    """North and east velocity from speed over ground and course over ground (true)."""
    return np.array([speed_m_s * math.cos(course_rad), speed_m_s * math.sin(course_rad)])


def is_linear() -> bool:
    """``h(x) = H x`` with a constant H (the filter then caches H)."""
    return True


def predict(x: np.ndarray) -> np.ndarray:
    return x[VEL][:2].copy()


def jacobian(x: np.ndarray, n: int) -> np.ndarray:
    H = np.zeros((2, n))
    H[0, 3] = H[1, 4] = 1.0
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
