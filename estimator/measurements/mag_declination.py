"""The declination of the earth-field states: ``h(x) = atan2(E_e, E_n)``, rad east of true north.

With 3-axis magnetometer fusion (estimator/measurements/mag_field.py) the field's horizontal
direction is a state, and a yaw error could hide in it; observing its declination against the
WMM's value at the origin ties it to true north, as PX4 ekf2 does (its 0.02 rad in flight is
``EKF_DECL_SIG``'s default). Innovations are wrapped to ±π.
"""

from __future__ import annotations

import math

import numpy as np

from mavnav.estimator.params import FilterParams
from mavnav.estimator.state import EARTH_FIELD


def is_linear() -> bool:
    return False


def predict_and_jacobian(x: np.ndarray, n: int) -> tuple[float, np.ndarray]:
    """``(h(x), H[0])``: ``∂h/∂E_n = −E_e / H²``, ``∂h/∂E_e = E_n / H²`` (H the horizontal field)."""
    north, east = float(x[EARTH_FIELD.start]), float(x[EARTH_FIELD.start + 1])
    k = 1.0 / (north * north + east * east)
    row = np.zeros(n)
    row[EARTH_FIELD.start], row[EARTH_FIELD.start + 1] = -east * k, north * k
    return math.atan2(east, north), row


def predict(x: np.ndarray) -> np.ndarray:
    return np.array([predict_and_jacobian(x, len(x))[0]])


def jacobian(x: np.ndarray, n: int) -> np.ndarray:
    return predict_and_jacobian(x, n)[1][None, :]


def noise(params: FilterParams) -> np.ndarray:
    return np.array([[params.declination_sigma_rad ** 2]])
