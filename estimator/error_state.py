"""Attitude as an error state (model ``bias``): the map between x and the covariance's δx.

x keeps the nominal state with a unit quaternion ``q̂`` (body FRD → NED); P is the covariance of
``δx = [δp, δv, δθ, δb_g, δb_a (, δE, δb_m)]`` where the true attitude is ``q = δq(δθ) ⊗ q̂``:
``δθ`` is a rotation vector in NED (rad), left-multiplied as PX4 ekf2 applies its correction
(``quat_nominal = delta_quat * quat_nominal``). Every other error is the plain difference.

- a measurement model written against the full quaternion gets its δθ Jacobian by the chain rule,
  ``H_δθ = H_q ∂q/∂δθ`` with ``∂q/∂δθ = ½ Q_R(q̂)[:, 1:]`` (:func:`error_jacobian`);
- an update's correction is injected multiplicatively, ``q̂ ← δq(δθ̂) ⊗ q̂`` (:func:`injected`),
  and the attitude error then refers to the new nominal: ``δθ' = log(δq(δθ) ⊗ δq(δθ̂)⁻¹)``,
  whose Jacobian at the expected error ``δθ = δθ̂`` is the left Jacobian of SO(3), ``J_l(δθ̂)``,
  so P's attitude rows and columns are multiplied by it (the covariance reset; ekf2 leaves it out,
  it is ``I + ½ [δθ̂]×`` to first order and matters only for large corrections).
"""

from __future__ import annotations

import math

import numpy as np

from mavnav.estimator.quaternion import quat_multiply, quat_right_matrix
from mavnav.estimator.state import QUAT

_ATT = slice(6, 9)        # δθ in P (estimator/state.ERR_ATT)
# The additive quaternion's update counted as diverged when it moved |q| by 10 % (ekf.QUAT_NORM_TOLERANCE);
# a correction ½δθ orthogonal to q does that at |δθ| = 2 √(1.1² − 1) ≈ 0.92 rad. The error state cannot
# lose its norm, so the same limit is kept on the rotation itself: without it a wrecked filter (every
# σ at its minimum, tests/reliability/test_param_safety.py) turned 170° without ever reporting a divergence.
MAX_CORRECTION_RAD = 2.0 * math.sqrt(1.1 ** 2 - 1.0)


def dq_dtheta(q: np.ndarray) -> np.ndarray:
    """``∂q/∂δθ`` at ``δθ = 0`` for ``q = δq(δθ) ⊗ q̂``: ``½ Q_R(q̂)[:, 1:]``, shape (4, 3)."""
    return 0.5 * quat_right_matrix(q)[:, 1:]


def error_jacobian(H: np.ndarray, q: np.ndarray | None) -> np.ndarray:
    """A Jacobian over x, (m, n), as one over δx, (m, n − 1): the quaternion's 4 columns become δθ's 3.

    ``q`` None: H must not depend on the quaternion (a linear model), its δθ columns are zero.
    """
    H = np.atleast_2d(H)
    He = np.empty((H.shape[0], H.shape[1] - 1))
    He[:, :6] = H[:, :6]
    if q is None:
        if np.any(H[:, QUAT]):
            raise ValueError("a Jacobian with quaternion columns needs the quaternion it was taken at")
        He[:, _ATT] = 0.0
    else:
        He[:, _ATT] = np.dot(H[:, QUAT], dq_dtheta(q))
    He[:, 9:] = H[:, 10:]
    return He


def error_row(row: np.ndarray, q: np.ndarray) -> np.ndarray:
    """:func:`error_jacobian` for one row, shape (n,) → (n − 1,)."""
    out = np.empty(row.shape[0] - 1)
    out[:6] = row[:6]
    out[_ATT] = np.dot(row[QUAT], dq_dtheta(q))
    out[9:] = row[10:]
    return out


def left_jacobian(phi) -> np.ndarray:
    """``J_l(φ) = I + a [φ]× + b [φ]×²`` of SO(3), ``a = (1 − cos θ)/θ²``, ``b = (θ − sin θ)/θ³``, θ = |φ| rad."""
    px, py, pz = (float(v) for v in phi)
    n2 = px * px + py * py + pz * pz
    if n2 < 1e-4:         # series: exact to ~1e-15 here
        a = 0.5 - n2 / 24.0 + n2 * n2 / 720.0
        b = 1.0 / 6.0 - n2 / 120.0 + n2 * n2 / 5040.0
    else:
        n = math.sqrt(n2)
        a = (1.0 - math.cos(n)) / n2
        b = (n - math.sin(n)) / (n2 * n)
    d = 1.0 - b * n2
    return np.array([[d + b * px * px, -a * pz + b * px * py, a * py + b * px * pz],
                     [a * pz + b * px * py, d + b * py * py, -a * px + b * py * pz],
                     [-a * py + b * px * pz, a * px + b * py * pz, d + b * pz * pz]])


def injected(x: np.ndarray, dx: np.ndarray) -> np.ndarray:
    """``x ⊞ δx``: ``q ← δq(δθ) ⊗ q`` (renormalised), every other state plus its error; a fresh array."""
    x_new = np.empty_like(x)
    x_new[:6] = x[:6] + dx[:6]
    x_new[10:] = x[10:] + dx[9:]
    # δq(δθ) ⊗ q in floats (an update's hot path: the numpy form of delta_quat and quat_multiply cost ~8 µs)
    tx, ty, tz = dx[6].item(), dx[7].item(), dx[8].item()
    angle = math.sqrt(tx * tx + ty * ty + tz * tz)
    dw, k = (1.0, 0.5) if angle < 1e-12 else (math.cos(0.5 * angle), math.sin(0.5 * angle) / angle)
    dx_, dy_, dz_ = k * tx, k * ty, k * tz
    w, qx, qy, qz = x[6].item(), x[7].item(), x[8].item(), x[9].item()
    rw = dw * w - dx_ * qx - dy_ * qy - dz_ * qz
    rx = dw * qx + dx_ * w + dy_ * qz - dz_ * qy
    ry = dw * qy - dx_ * qz + dy_ * w + dz_ * qx
    rz = dw * qz + dx_ * qy - dy_ * qx + dz_ * w
    inv = 1.0 / math.sqrt(rw * rw + rx * rx + ry * ry + rz * rz)
    x_new[6:10] = (rw * inv, rx * inv, ry * inv, rz * inv)
    return x_new


def rotation_vector(q: np.ndarray) -> np.ndarray:
    """The rotation vector (rad) of a unit quaternion, the inverse of :func:`delta_quat` (|angle| ≤ π)."""
    q = q if q[0] >= 0 else -q
    s = math.sqrt(float(np.dot(q[1:], q[1:])))
    if s < 1e-12:
        return 2.0 * q[1:]
    return 2.0 * math.atan2(s, float(q[0])) / s * q[1:]


def difference(x1: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """``x1 ⊟ x0``: the δx that :func:`injected` turns x0 into x1 with (for tests and numeric Jacobians)."""
    conj = x0[QUAT] * np.array([1.0, -1.0, -1.0, -1.0])
    return np.concatenate([x1[:6] - x0[:6], rotation_vector(quat_multiply(x1[QUAT], conj)), x1[10:] - x0[10:]])


def reset_covariance(P: np.ndarray, dtheta) -> np.ndarray:
    """P after injecting ``δθ̂``: attitude rows and columns times ``J_l(δθ̂)`` (``G P Gᵀ``), in place.

    The attitude block is symmetrised (its two products are not bit-symmetric); P is returned.
    """
    G = left_jacobian(dtheta)
    top = np.dot(G, P[_ATT])
    block = np.dot(top[:, _ATT], G.T)
    top[:, _ATT] = 0.5 * (block + block.T)
    P[_ATT] = top
    P[:, _ATT] = top.T
    return P


def corrected(x: np.ndarray, dx: np.ndarray, P_new: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """An update's ``(x⁺, P⁺)``: ``δx`` injected (:func:`injected`) and P_new's attitude referred to the
    new nominal (:func:`reset_covariance`, in place: P_new is the update's own fresh array).

    A non-finite δx, or an attitude correction beyond :data:`MAX_CORRECTION_RAD`, gives a non-finite
    x⁺, for the filter's divergence check to find.
    """
    if not (np.isfinite(dx).all() and float(np.dot(dx[_ATT], dx[_ATT])) <= MAX_CORRECTION_RAD ** 2):
        return x + np.nan, P_new
    return injected(x, dx), reset_covariance(P_new, dx[_ATT])
