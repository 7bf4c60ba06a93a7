"""Magnetometer yaw: tilt-compensated heading ((2.7), (2.8)) observed as the quaternion's yaw (2.16).

``h(q) = atan2(2(q_x q_y + q_w q_z), q_w² + q_x² − q_y² − q_z²)``; innovations are wrapped to ±π.
"""

from __future__ import annotations

import math

import numpy as np

from mavnav.estimator.params import FilterParams
from mavnav.estimator.quaternion import yaw_from_quat
from mavnav.estimator.state import Q_W


def yaw_from_magnetometer(mag_frd: np.ndarray, roll_rad: float, pitch_rad: float, declination_rad: float) -> float:
    """True heading from a body-frame field vector and the current roll and pitch, rad (2.7)/(2.8)."""
    hx, hy, hz = (float(v) for v in mag_frd)
    sr, cr = math.sin(roll_rad), math.cos(roll_rad)
    sp, cp = math.sin(pitch_rad), math.cos(pitch_rad)
    mx = hx * cp + hy * sr * sp + hz * cr * sp
    my = hy * cr - hz * sr
    return math.atan2(-my, mx) + declination_rad


def is_linear() -> bool:
    """No: the yaw is a nonlinear function of q."""
    return False


def predict_and_jacobian(x: np.ndarray, n: int) -> tuple[float, np.ndarray]:
    """``(h(x), H[0])`` from one read of x: the filter's hot path, and the one formula of this model.

    ``∂h/∂q = (den ∂num − num ∂den) / (num² + den²)`` with ``∂num = 2(q_z, q_y, q_x, q_w)`` and
    ``∂den = 2(q_w, q_x, −q_y, −q_z)``.
    """
    w, qx, qy, qz = x[Q_W:Q_W + 4].tolist()
    num, den = 2 * (qx * qy + w * qz), w * w + qx * qx - qy * qy - qz * qz
    k = 2.0 / (num * num + den * den)
    row = np.zeros(n)
    row[Q_W:Q_W + 4] = (k * (den * qz - num * w), k * (den * qy - num * qx), k * (den * qx + num * qy),
                        k * (den * w + num * qz))
    return math.atan2(num, den), row


def predict(x: np.ndarray) -> np.ndarray:
    return np.array([yaw_from_quat(x[Q_W:Q_W + 4])])


def jacobian(x: np.ndarray, n: int) -> np.ndarray:
    return predict_and_jacobian(x, n)[1][None, :]


def noise(params: FilterParams) -> np.ndarray:
    return np.array([[params.mag_yaw_sigma_rad ** 2]])
