"""Sonar range to flat ground at NED down = 0 (the origin is on the ground below the start).

Thesis (2.15) observes ``p_sonar = p_d``; with NED down positive the range is ``−p_d`` (SPEC.md
§3: the platform 0.70 m above the floor sits at ``p_d = −0.70``). With ``tilt_correct`` the beam
along body z measures ``−p_d / cos φ cos θ``, where ``cos φ cos θ = R₃₃(q) = w² − x² − y² + z²``.
"""

from __future__ import annotations

import numpy as np

from mavnav.estimator.params import FilterParams
from mavnav.estimator.state import POS_D, Q_W


def is_linear(tilt_correct: bool) -> bool:
    """``h(x) = H x`` with a constant H (the filter then caches H): only without tilt correction."""
    return not tilt_correct


def predict_and_jacobian(x: np.ndarray, n: int, tilt_correct: bool) -> tuple[float, np.ndarray]:
    """``(h(x), H[0])`` from one read of x: the filter's hot path, and the one formula of this model."""
    _, _, p_d, _, _, _, w, qx, qy, qz = x[:10].tolist()
    row = np.zeros(n)
    if not tilt_correct:
        row[POS_D] = -1.0
        return -p_d, row
    r33 = w * w - qx * qx - qy * qy + qz * qz
    k = p_d / (r33 * r33) * 2.0
    row[POS_D] = -1.0 / r33
    row[Q_W:Q_W + 4] = (k * w, -k * qx, -k * qy, k * qz)
    return -p_d / r33, row


def predict(x: np.ndarray, tilt_correct: bool) -> np.ndarray:
    return np.array([predict_and_jacobian(x, len(x), tilt_correct)[0]])


def jacobian(x: np.ndarray, n: int, tilt_correct: bool) -> np.ndarray:
    return predict_and_jacobian(x, n, tilt_correct)[1][None, :]


def noise(params: FilterParams) -> np.ndarray:
    return np.array([[params.sonar_sigma_m ** 2]])
