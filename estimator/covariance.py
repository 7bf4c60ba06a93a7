"""The filter's covariance bookkeeping as pure functions: the initial P, widening, the health
check, and the pose/velocity covariances the ODOMETRY message carries."""

from __future__ import annotations

import math

import numpy as np

from mavnav.estimator.options import InitialSigmas
from mavnav.estimator.quaternion import euler_jacobian, quat_left_matrix, quat_right_matrix
from mavnav.estimator.state import EARTH_FIELD, MAG_BIAS, POS, QUAT, VEL, StateLayout

POS_VAR_LIMIT_M2 = 1.0e10     # covariance blow-up thresholds that trigger a reset
VEL_VAR_LIMIT = 1.0e6
UNSET_FIELD_VAR_G2 = 1.0      # the earth-field states before their first sample (then reset from it)


def initial_covariance(layout: StateLayout, x: np.ndarray, s: InitialSigmas) -> np.ndarray:
    """P at a start or a divergence reset: independent blocks from the initial σ."""
    P = np.zeros((layout.size, layout.size))
    P[POS, POS] = np.diag([s.pos_m ** 2, s.pos_m ** 2, (s.pos_m if s.pos_down_m is None else s.pos_down_m) ** 2])
    P[VEL, VEL] = np.eye(3) * s.vel_m_s ** 2
    q = x[QUAT]
    xi = quat_left_matrix(q)[:, 1:]   # δq ≈ ½ Ξ δθ for a small body rotation δθ
    att_var = np.diag([s.roll_pitch_rad ** 2, s.roll_pitch_rad ** 2, s.yaw_rad ** 2])
    P[QUAT, QUAT] = 0.25 * xi @ att_var @ xi.T + s.quat_norm ** 2 * np.outer(q, q)
    if layout.has_bias:
        P[10:13, 10:13] = np.eye(3) * s.gyro_bias_rad_s ** 2
        P[13:16, 13:16] = np.eye(3) * s.accel_bias_m_s2 ** 2
    if layout.has_mag_field:
        P[EARTH_FIELD, EARTH_FIELD] = np.eye(3) * UNSET_FIELD_VAR_G2
        P[MAG_BIAS, MAG_BIAS] = np.eye(3) * s.mag_bias_g ** 2
    return P


def widened(P: np.ndarray, q: np.ndarray, att_sigma_rad: float, vel_sigma_m_s: float,
            pos_sigma_m: float) -> np.ndarray:
    """P with at least these σ (rad per body axis, m/s, m); variances already larger are kept.

    For an input known to be wrong by an unknown amount (a saturated IMU): the propagation went on
    with clipped readings, so the state may be far off; wide variances let the next GPS and
    magnetometer updates pull it back instead of being gated out. Only diagonal variance is
    added, so P stays symmetric positive definite.
    """
    P = P.copy()
    for block, sigma in ((POS, pos_sigma_m), (VEL, vel_sigma_m_s)):
        idx = np.arange(block.start, block.stop)
        P[idx, idx] += np.maximum(0.0, sigma * sigma - P[idx, idx])
    if att_sigma_rad > 0.0:
        xi = quat_left_matrix(q)[:, 1:]        # δq = ½ Ξ δθ, δθ = 2 Ξᵀ δq (unit q)
        att_var = 4.0 * np.diagonal(xi.T @ P[QUAT, QUAT] @ xi)
        extra = np.maximum(0.0, att_sigma_rad * att_sigma_rad - att_var)
        P[QUAT, QUAT] += 0.25 * xi @ np.diag(extra) @ xi.T
    return P


def with_state_reset(x: np.ndarray, P: np.ndarray, k: int, value: float, sigma: float):
    """``(x, P)`` with state ``k`` set to ``value`` (σ ``sigma``) and its correlations dropped, fresh arrays."""
    x, P = x.copy(), P.copy()
    x[k] = value
    P[k, :] = 0.0
    P[:, k] = 0.0
    P[k, k] = sigma ** 2
    return x, P


def with_yaw_reset(x: np.ndarray, P: np.ndarray, yaw_change_rad: float, yaw_sigma_rad: float):
    """``(x, P)`` turned by ``yaw_change_rad`` about NED down, the yaw σ set and its correlations dropped.

    The attitude becomes ``q_z(δψ) ⊗ q`` (an earth-frame turn: roll and pitch unchanged), and the
    quaternion block follows that linear map, ``q ↦ Q_L(q_z) q``. Then, with ``u = ½ Q_R(q)[:, 3]``
    the way an earth-frame yaw perturbation moves q (``δq = u δψ``) and ``j = ∂ψ/∂q`` (``j u = 1``),
    the oblique projection ``Π = I − u j`` takes the yaw out of P (``j Π = 0``) while leaving
    roll, pitch and the norm direction as they were (``∂(roll, pitch)/∂q · u = 0``, ``j q = 0``),
    and ``σ² u uᵀ`` puts the new yaw variance in: the yaw is σ, correlated with nothing. Fresh arrays.
    """
    half = 0.5 * yaw_change_rad
    turn = quat_left_matrix(np.array([math.cos(half), 0.0, 0.0, math.sin(half)]))
    x = x.copy()
    x[QUAT] = turn @ x[QUAT]
    u = 0.5 * quat_right_matrix(x[QUAT])[:, 3]
    j = euler_jacobian(x[QUAT])[2]
    T = np.eye(len(x))
    T[QUAT, QUAT] = (np.eye(4) - np.outer(u, j)) @ turn
    P = T @ P @ T.T
    P[QUAT, QUAT] += yaw_sigma_rad ** 2 * np.outer(u, u)
    return x, 0.5 * (P + P.T)


def healthy(P: np.ndarray) -> bool:
    """Finite, positive diagonal, position and velocity variances below the reset limits."""
    diag = np.diagonal(P)
    return bool(math.isfinite(float(P.sum())) and diag.min() > 0.0 and diag[:3].max() < POS_VAR_LIMIT_M2
                and diag[3:6].max() < VEL_VAR_LIMIT)


def pose_covariance(x: np.ndarray, P: np.ndarray) -> np.ndarray:
    """6×6 covariance of ``[p_n, p_e, p_d, roll, pitch, yaw]`` (m², rad²), via ∂euler/∂q."""
    J = euler_jacobian(x[QUAT])          # only position and q enter: small blocks
    cross = P[POS, QUAT] @ J.T
    C = np.empty((6, 6))
    C[0:3, 0:3] = P[POS, POS]
    C[0:3, 3:6] = cross
    C[3:6, 0:3] = cross.T
    C[3:6, 3:6] = J @ P[QUAT, QUAT] @ J.T
    return C


def velocity_covariance(P: np.ndarray, gyro_sigma_rad_s, has_bias: bool) -> np.ndarray:
    """6×6 covariance of ``[v_n, v_e, v_d, p, q, r]`` (m²/s², rad²/s²): body rates from gyro noise + bias."""
    C = np.zeros((6, 6))
    C[0:3, 0:3] = P[VEL, VEL]
    rate_var = np.square(gyro_sigma_rad_s)
    if has_bias:
        rate_var = rate_var + np.diagonal(P)[10:13]
    C[3:6, 3:6] = np.diag(rate_var)
    return C
