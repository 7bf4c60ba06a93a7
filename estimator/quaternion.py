"""Quaternion and rotation helpers (Hamilton, scalar first, body FRD → NED; see conventions).

Rotation matrices use the homogeneous form ``R(q) = (w² − |v|²) I + 2 v vᵀ + 2 w [v]×``, which
equals the usual one for a unit quaternion; the filter's Jacobians differentiate this same form.
"""

from __future__ import annotations

import math

import numpy as np


def quat_multiply(q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Hamilton product ``q ⊗ p`` of two scalar-first quaternions, shape (4,)."""
    qw, qx, qy, qz = q
    pw, px, py, pz = p
    return np.array([
        qw * pw - qx * px - qy * py - qz * pz,
        qw * px + qx * pw + qy * pz - qz * py,
        qw * py - qx * pz + qy * pw + qz * px,
        qw * pz + qx * py - qy * px + qz * pw,
    ])


def quat_left_matrix(q: np.ndarray) -> np.ndarray:
    """``Q_L(q)`` with ``q ⊗ p = Q_L(q) p``, shape (4, 4)."""
    w, x, y, z = q
    return np.array([[w, -x, -y, -z], [x, w, -z, y], [y, z, w, -x], [z, -y, x, w]])


def quat_right_matrix(p: np.ndarray) -> np.ndarray:
    """``Q_R(p)`` with ``q ⊗ p = Q_R(p) q``, shape (4, 4)."""
    w, x, y, z = p
    return np.array([[w, -x, -y, -z], [x, w, z, -y], [y, -z, w, x], [z, y, -x, w]])


def quat_to_dcm(q: np.ndarray) -> np.ndarray:
    """``c_bn``: rotation matrix taking body FRD vectors to NED, shape (3, 3)."""
    w, x, y, z = q
    return np.array([
        [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
    ])


def quat_from_dcm(c_bn: np.ndarray) -> np.ndarray:
    """Rotation matrix (body → NED) → unit quaternion with w ≥ 0 (Shepperd's method)."""
    m = c_bn
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return -q if q[0] < 0 else q


def quat_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """ZYX Euler angles → unit quaternion (thesis (2.6))."""
    cr, sr = math.cos(roll_rad / 2), math.sin(roll_rad / 2)
    cp, sp = math.cos(pitch_rad / 2), math.sin(pitch_rad / 2)
    cy, sy = math.cos(yaw_rad / 2), math.sin(yaw_rad / 2)
    return np.array([
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ])


def euler_from_quat(q: np.ndarray) -> np.ndarray:
    """Unit quaternion → ZYX Euler angles ``[roll, pitch, yaw]`` in rad (yaw in (−π, π])."""
    w, x, y, z = q
    roll = math.atan2(2 * (w * x + y * z), w * w - x * x - y * y + z * z)
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - x * z))))
    yaw = math.atan2(2 * (w * z + x * y), w * w + x * x - y * y - z * z)
    return np.array([roll, pitch, yaw])


def euler_jacobian(q: np.ndarray) -> np.ndarray:
    """∂[roll, pitch, yaw]/∂q at a unit quaternion, shape (3, 4), closed form.

    Maps the filter's 4×4 quaternion covariance to roll/pitch/yaw variances: Σ_e = J Σ_q Jᵀ.
    (Plain floats: this runs for every ODOMETRY.)
    """
    w, x, y, z = (float(v) for v in q)
    n1, d1 = 2 * (w * x + y * z), w * w - x * x - y * y + z * z
    s = max(-1.0 + 1e-12, min(1.0 - 1e-12, 2 * (w * y - x * z)))
    n3, d3 = 2 * (w * z + x * y), w * w + x * x - y * y - z * z
    k1, k3 = 2.0 / (n1 * n1 + d1 * d1), 2.0 / (n3 * n3 + d3 * d3)
    k2 = 2.0 / math.sqrt(1.0 - s * s)
    return np.array([
        [k1 * (d1 * x - n1 * w), k1 * (d1 * w + n1 * x), k1 * (d1 * z + n1 * y), k1 * (d1 * y - n1 * z)],
        [k2 * y, -k2 * z, k2 * w, -k2 * x],
        [k3 * (d3 * z - n3 * w), k3 * (d3 * y - n3 * x), k3 * (d3 * x + n3 * y), k3 * (d3 * w + n3 * z)],
    ])


def delta_quat(rotation_vector_rad: np.ndarray) -> np.ndarray:
    """Exact quaternion of a rotation vector ``φ = ω dt``: ``[cos(|φ|/2), sin(|φ|/2) φ/|φ|]``."""
    angle = math.sqrt(float(np.dot(rotation_vector_rad, rotation_vector_rad)))
    if angle < 1e-12:
        return np.array([1.0, *(0.5 * rotation_vector_rad)])
    s = math.sin(angle / 2) / angle
    return np.array([math.cos(angle / 2), *(s * rotation_vector_rad)])


def yaw_from_quat(q: np.ndarray) -> float:
    """Yaw ψ of the thesis's magnetometer observation (2.16), rad."""
    w, x, y, z = q
    return math.atan2(2 * (x * y + w * z), w * w + x * x - y * y - z * z)


def wrap_pi(angle_rad: float) -> float:
    """Wrap an angle to [−π, π)."""
    return (angle_rad + math.pi) % (2 * math.pi) - math.pi
