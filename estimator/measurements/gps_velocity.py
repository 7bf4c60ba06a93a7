"""GPS horizontal velocity from RMC speed over ground and course: ``h(x) = [v_n, v_e]``, m/s.

RMC carries no vertical speed, so only north and east are observed. Not in the thesis (its ch. 5.1
names it as future work); model ``bias`` uses it.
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
