"""Magnetometer yaw: tilt-compensated heading ((2.7), (2.8)) observed as the quaternion's yaw (2.16).

``h(q) = atan2(2(q_x q_y + q_w q_z), q_w² + q_x² − q_y² − q_z²)``; innovations are wrapped to ±π.

Motor currents and steel bend the field the magnetometer sees (real logs: a heading that wanders
with throttle). A disturbed field shows as a magnitude or an inclination (dip) unlike the
undisturbed one, which the heading alone cannot see, so model ``bias`` compares both with the
field at alignment (:func:`disturbance_scale`): the heading's variance grows with the misfit
(σ² × (1 + (Δ|B|/|B| / 10 %)² + (Δdip / 3°)²)), and beyond 30 % or 15° the sample is refused.
"""

from __future__ import annotations

import math

import numpy as np

from mavnav.estimator.params import FilterParams
from mavnav.estimator.quaternion import quat_to_dcm, yaw_from_quat
from mavnav.estimator.state import Q_W


def yaw_from_magnetometer(mag_frd: np.ndarray, roll_rad: float, pitch_rad: float, declination_rad: float) -> float:
    """True heading from a body-frame field vector and the current roll and pitch, rad (2.7)/(2.8)."""
    hx, hy, hz = (float(v) for v in mag_frd)
    sr, cr = math.sin(roll_rad), math.cos(roll_rad)
    sp, cp = math.sin(pitch_rad), math.cos(pitch_rad)
    mx = hx * cp + hy * sr * sp + hz * cr * sp
    my = hy * cr - hz * sr
    return math.atan2(-my, mx) + declination_rad


MAGNITUDE_SCALE, INCLINATION_SCALE_RAD = 0.10, math.radians(3.0)
MAGNITUDE_LIMIT, INCLINATION_LIMIT_RAD = 0.30, math.radians(15.0)


def field_magnitude_and_inclination(mag_frd: np.ndarray, quat: np.ndarray) -> tuple[float, float]:
    """|B| (the field's unit) and its inclination below the horizontal (rad), levelled with ``quat``."""
    b = quat_to_dcm(np.asarray(quat, dtype=float)) @ np.asarray(mag_frd, dtype=float)
    return float(np.linalg.norm(b)), math.atan2(float(b[2]), math.hypot(float(b[0]), float(b[1])))


def disturbance_scale(magnitude: float, inclination_rad: float, ref_magnitude: float,
                      ref_inclination_rad: float) -> float:
    """Factor on the heading variance for a field this far from the reference; ``inf``: refuse it."""
    rel = abs(magnitude / ref_magnitude - 1.0) if ref_magnitude > 0 else math.inf
    dip = abs(inclination_rad - ref_inclination_rad)
    if not (rel <= MAGNITUDE_LIMIT and dip <= INCLINATION_LIMIT_RAD):
        return math.inf
    return 1.0 + (rel / MAGNITUDE_SCALE) ** 2 + (dip / INCLINATION_SCALE_RAD) ** 2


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
