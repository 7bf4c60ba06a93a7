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


def is_linear(tilt_correct: bool) -> bool:
    """``h(x) = H x`` with a constant H (the filter then caches H): only without tilt correction."""
    return not tilt_correct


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


def predict_and_jacobian(x: np.ndarray, n: int, tilt_correct: bool) -> tuple[float, np.ndarray]:
    """``(h(x), H[0])`` from one read of x: the filter's hot path (tests hold it to the two above)."""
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


def noise(params: FilterParams) -> np.ndarray:
    return np.array([[params.sonar_sigma_m ** 2]])
