"""The measurement update as a pure function (Joseph form, any gain).

``P⁺ = (I − K H) P⁻ (I − K H)ᵀ + K R Kᵀ``, evaluated without forming ``I − K H`` as
``P⁻ − K (H P⁻) − (K (H P⁻))ᵀ + K S Kᵀ`` (algebraically identical, valid for a suboptimal
gain such as one with the attitude rows zeroed, thesis §4.4.1).
"""

from __future__ import annotations

import numpy as np


def innovation_covariance(P: np.ndarray, H: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(H P, S = H P Hᵀ + R)``."""
    HP = H @ P
    return HP, HP @ H.T + R


def nis(innovation: np.ndarray, S_inv: np.ndarray) -> float:
    """Normalised innovation squared ``yᵀ S⁻¹ y``."""
    return float(innovation @ S_inv @ innovation)


def joseph_update(x: np.ndarray, P: np.ndarray, innovation: np.ndarray, HP: np.ndarray, S: np.ndarray,
                  S_inv: np.ndarray, frozen_rows: slice | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Apply the update; returns fresh ``(x⁺, P⁺)``, symmetrised.

    Parameters
    ----------
    innovation : (m,) ``z − h(x⁻)``
    HP, S, S_inv : from :func:`innovation_covariance` and the inverse of S
    frozen_rows : states the update must not change (their gain rows are zeroed)
    """
    K = HP.T @ S_inv
    if frozen_rows is not None:
        K[frozen_rows] = 0.0
    KHP = K @ HP
    P_new = P - KHP - KHP.T + K @ S @ K.T
    P_new += P_new.T
    P_new *= 0.5
    return x + K @ innovation, P_new


def small_inverse(S: np.ndarray) -> np.ndarray:
    """Inverse of a 1×1, 2×2 or 3×3 symmetric positive-definite matrix, closed form."""
    m = S.shape[0]
    if m == 1:
        return np.array([[1.0 / S[0, 0]]])
    if m == 2:
        a, b, d = S[0, 0], S[0, 1], S[1, 1]
        det = a * d - b * b
        return np.array([[d, -b], [-b, a]]) / det
    if m == 3:
        a, b, c = S[0, 0], S[0, 1], S[0, 2]
        d, e, f = S[1, 1], S[1, 2], S[2, 2]
        c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
        det = a * c00 + b * c01 + c * c02
        return np.array([[c00, c01, c02], [c01, a * f - c * c, b * c - a * e],
                         [c02, b * c - a * e, a * d - b * b]]) / det
    return np.linalg.inv(S)
