"""Sonar range to flat ground at NED down = 0 (the origin is on the ground below the start).

Thesis (2.15) observes ``p_sonar = p_d``; with NED down positive the range is ``−p_d`` (SPEC.md
§3: the platform 0.70 m above the floor sits at ``p_d = −0.70``). With ``tilt_correct`` the beam
along body z measures ``−p_d / cos φ cos θ``, where ``cos φ cos θ = R₃₃(q) = w² − x² − y² + z²``.
"""

from __future__ import annotations

import numpy as np

from estimator.params import FilterParams
from estimator.state import POS_D, Q_W


def _r33(x: np.ndarray) -> float:
    w, qx, qy, qz = x[Q_W:Q_W + 4]
    return w * w - qx * qx - qy * qy + qz * qz


def predict(x: np.ndarray, tilt_correct: bool) -> np.ndarray:
    height = -x[POS_D]
    return np.array([height / _r33(x) if tilt_correct else height])


def jacobian(x: np.ndarray, n: int, tilt_correct: bool) -> np.ndarray:
    H = np.zeros((1, n))
    if not tilt_correct:
        H[0, POS_D] = -1.0
        return H
    r33 = _r33(x)
    w, qx, qy, qz = x[Q_W:Q_W + 4]
    H[0, POS_D] = -1.0 / r33
    H[0, Q_W:Q_W + 4] = x[POS_D] / (r33 * r33) * 2.0 * np.array([w, -qx, -qy, qz])
    return H


def noise(params: FilterParams) -> np.ndarray:
    return np.array([[params.sonar_sigma_m ** 2]])
