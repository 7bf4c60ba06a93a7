"""Sonar range to flat ground at NED down = 0 (the origin is on the ground below the start).

Thesis (2.15) observes ``p_sonar = p_d``; with NED down positive the range is ``−p_d`` (SPEC.md
§3: the platform 0.70 m above the floor sits at ``p_d = −0.70``). With ``tilt_correct`` the beam
along body z measures ``−p_d / cos φ cos θ``, where ``cos φ cos θ = R₃₃(q) = w² − x² − y² + z²``.
With the sonar at ``offset_frd_m`` from the reference point (a lever arm), its own height is
``−(p_d + (C_bn(q) r)_d)``, which replaces ``−p_d`` above.
"""

from __future__ import annotations

import numpy as np

from mavnav.estimator.lever_arm import rotated_arm
from mavnav.estimator.params import FilterParams
from mavnav.estimator.state import POS_D, Q_W, QUAT

NO_OFFSET = (0.0, 0.0, 0.0)


def is_linear(tilt_correct: bool, offset_frd_m=NO_OFFSET) -> bool:
    """``h(x) = H x`` with a constant H (the filter then caches H): only without tilt correction
    and lever arm."""
    return not tilt_correct and not any(offset_frd_m)


def predict_and_jacobian(x: np.ndarray, n: int, tilt_correct: bool, offset_frd_m=NO_OFFSET) -> tuple[float, np.ndarray]:
    """``(h(x), H[0])`` from one read of x: the filter's hot path, and the one formula of this model."""
    _, _, p_d, _, _, _, w, qx, qy, qz = x[:10].tolist()
    row = np.zeros(n)
    if any(offset_frd_m):
        arm, arm_jac = rotated_arm(x[QUAT], offset_frd_m)
        p_d += float(arm[2])                      # the sonar's own down position
        row[QUAT] = -arm_jac[2]
    if not tilt_correct:
        row[POS_D] = -1.0
        return -p_d, row
    r33 = w * w - qx * qx - qy * qy + qz * qz
    k = p_d / (r33 * r33) * 2.0
    row[POS_D] = -1.0 / r33
    row[Q_W:Q_W + 4] = row[Q_W:Q_W + 4] / r33 + (k * w, -k * qx, -k * qy, k * qz)
    return -p_d / r33, row


def predict(x: np.ndarray, tilt_correct: bool, offset_frd_m=NO_OFFSET) -> np.ndarray:
    return np.array([predict_and_jacobian(x, len(x), tilt_correct, offset_frd_m)[0]])


def jacobian(x: np.ndarray, n: int, tilt_correct: bool, offset_frd_m=NO_OFFSET) -> np.ndarray:
    return predict_and_jacobian(x, n, tilt_correct, offset_frd_m)[1][None, :]


def noise(params: FilterParams) -> np.ndarray:
    return np.array([[params.sonar_sigma_m ** 2]])
