"""Plain, straightforward numpy versions of the thesis filter's steps, for speed comparison.

Written the way a textbook (or the thesis's own prototype) would: fresh arrays each call,
``np.dot``, ``np.linalg.inv``, full matrices. They compute the same numbers as the filter
(benchmarks/estimator_speed.py checks that before timing).
"""

from __future__ import annotations

import numpy as np

G_NED = np.array([0.0, 0.0, 9.80665])


def dcm(q):
    w, x, y, z = q
    return np.array([
        [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
    ])


def quat_left(q):
    w, x, y, z = q
    return np.array([[w, -x, -y, -z], [x, w, -z, y], [y, z, w, -x], [z, -y, x, w]])


def quat_right(p):
    w, x, y, z = p
    return np.array([[w, -x, -y, -z], [x, w, z, -y], [y, -z, w, x], [z, y, -x, w]])


def skew(a):
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


def delta_quat_jacobian(phi):
    n = np.linalg.norm(phi)
    if n < 1e-2:
        c, s, hw, k = 1 - n**2 / 8 + n**4 / 384, 0.5 - n**2 / 48 + n**4 / 3840, 0.25 - n**2 / 96, -1 / 24 + n**2 / 960
    else:
        c, s, hw, k = np.cos(n / 2), np.sin(n / 2) / n, np.sin(n / 2) / (2 * n), (np.cos(n / 2) * n / 2
                                                                                  - np.sin(n / 2)) / n**3
    dq = np.concatenate([[c], s * phi])
    J = np.vstack([-hw * phi, s * np.eye(3) + k * np.outer(phi, phi)])
    return dq, J


def predict(x, P, gyro, accel, dt, Q):
    """Thesis predict: x⁻ = f(x, u), P⁻ = A P Aᵀ + W Q Wᵀ."""
    p, v, q = x[0:3], x[3:6], x[6:10]
    C = dcm(q)
    dq, J = delta_quat_jacobian(gyro * dt)
    x_new = np.concatenate([p + v * dt, v + (np.dot(C, accel) + G_NED) * dt, np.dot(quat_left(q), dq)])
    w, vec = q[0], q[1:]
    dRa_dq = np.hstack([
        (2 * w * accel + 2 * np.cross(vec, accel)).reshape(3, 1),
        2 * np.dot(vec, accel) * np.eye(3) + 2 * np.outer(vec, accel) - 2 * np.outer(accel, vec) - 2 * w * skew(accel),
    ])
    A = np.eye(10)
    A[0:3, 3:6] = np.eye(3) * dt
    A[3:6, 6:10] = dRa_dq * dt
    A[6:10, 6:10] = quat_right(dq)
    W = np.zeros((10, 6))
    W[3:6, 0:3] = C * dt
    W[6:10, 3:6] = np.dot(quat_left(q), J) * dt
    P_new = np.dot(np.dot(A, P), A.T) + np.dot(np.dot(W, Q), W.T)
    return x_new, 0.5 * (P_new + P_new.T)


def update(x, P, z, h, H, R, frozen=None):
    """Textbook EKF update with the Joseph-form covariance; ``frozen`` states get no gain."""
    S = np.dot(np.dot(H, P), H.T) + R
    K = np.dot(np.dot(P, H.T), np.linalg.inv(S))
    if frozen is not None:
        K[frozen] = 0.0
    x_new = x + np.dot(K, z - h)
    L = np.eye(len(x)) - np.dot(K, H)
    P_new = np.dot(np.dot(L, P), L.T) + np.dot(np.dot(K, R), K.T)
    return x_new, 0.5 * (P_new + P_new.T)


def gps_update(x, P, z, sigma_xy, sigma_z, frozen=None):
    H = np.hstack([np.eye(3), np.zeros((3, len(x) - 3))])
    R = np.diag([sigma_xy**2, sigma_xy**2, sigma_z**2])
    return update(x, P, z, np.dot(H, x), H, R, frozen)


def sonar_update(x, P, range_m, sigma, frozen=None):
    H = np.zeros((1, len(x)))
    H[0, 2] = -1.0
    return update(x, P, np.array([range_m]), np.dot(H, x), H, np.array([[sigma**2]]), frozen)


def sonar_tilt_update(x, P, range_m, sigma):
    """Model bias's sonar: slant range ``−p_d / R₃₃(q)`` along body z, with its Jacobian."""
    p_d = x[2]
    w, qx, qy, qz = x[6:10]
    r33 = w * w - qx * qx - qy * qy + qz * qz
    H = np.zeros((1, len(x)))
    H[0, 2] = -1.0 / r33
    H[0, 6:10] = p_d / r33**2 * 2.0 * np.array([w, -qx, -qy, qz])
    return update(x, P, np.array([range_m]), np.array([-p_d / r33]), H, np.array([[sigma**2]]))
