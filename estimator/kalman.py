"""The measurement update as pure functions, in Joseph form for any gain.

Joseph form ``P⁺ = (I − K H) P⁻ (I − K H)ᵀ + K R Kᵀ`` multiplied out is
``P⁺ = P⁻ − K (H P⁻) − (H P⁻)ᵀ Kᵀ + K S Kᵀ`` with ``S = H P⁻ Hᵀ + R`` — the same expression for
*any* K, which matters because the thesis's option of leaving the quaternion out of
position/velocity updates (§4.4.1) zeroes rows of the optimal gain. Evaluating it in this
order avoids forming the n×n ``I − K H`` and costs a handful of small products
(benchmarks/estimator_speed.py compares it with the textbook evaluation).
"""

from __future__ import annotations

import numpy as np


def innovation_covariance(P: np.ndarray, H: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(H P, S = H P Hᵀ + R)``."""
    HP = H @ P
    return HP, HP @ H.T + R


def joseph_update(x: np.ndarray, P: np.ndarray, innovation: np.ndarray, HP: np.ndarray, S: np.ndarray,
                  S_inv: np.ndarray, frozen_rows: slice | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Vector update; returns fresh ``(x⁺, P⁺)``, P⁺ symmetrised.

    Parameters
    ----------
    innovation : (m,) ``z − h(x⁻)``
    HP, S : from :func:`innovation_covariance`; S_inv : its inverse
    frozen_rows : states the update must not change (their gain rows are zeroed)
    """
    K = HP.T @ S_inv
    if frozen_rows is not None:
        K[frozen_rows] = 0.0
    KHP = K @ HP
    P_new = P - KHP
    P_new -= KHP.T
    P_new += (K @ S) @ K.T
    P_new += P_new.T
    P_new *= 0.5
    return x + K @ innovation, P_new


def joseph_update_scalar(x: np.ndarray, P: np.ndarray, innovation: float, hp: np.ndarray, s: float,
                         frozen_rows: slice | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Scalar update with ``hp = H P`` as a vector and ``s = H P Hᵀ + R`` as a float.

    Symmetric by construction: ``P − (A + Aᵀ) + s·K Kᵀ`` with ``A = K hpᵀ``; each term is
    bitwise symmetric (a + b = b + a and K_i K_j = K_j K_i in IEEE arithmetic), so P⁺ is exactly
    symmetric whenever P is, with no separate symmetrisation pass.
    """
    K = hp * (1.0 / s)
    if frozen_rows is not None:
        K[frozen_rows] = 0.0
    Kc, Kr = K[:, None], K[None, :]
    A = np.dot(Kc, hp[None, :])
    P_new = P - (A + A.T)
    P_new += np.dot(Kc, Kr) * s
    return x + K * innovation, P_new


def small_inverse(S: np.ndarray) -> np.ndarray:
    """Inverse of a 2×2 or 3×3 symmetric positive-definite matrix, closed form."""
    m = S.shape[0]
    if m == 2:
        (a, b), (_, d) = S.tolist()
        det = a * d - b * b
        return np.array([[d / det, -b / det], [-b / det, a / det]])
    if m == 3:
        (a, b, c), (_, d, e), (_, _, f) = S.tolist()
        c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
        det = a * c00 + b * c01 + c * c02
        c11, c12, c22 = a * f - c * c, b * c - a * e, a * d - b * b
        return np.array([[c00, c01, c02], [c01, c11, c12], [c02, c12, c22]]) * (1.0 / det)
    return np.linalg.inv(S)
