"""Plain, straightforward numpy versions of the thesis filter's steps, for speed comparison.

Written the way a textbook (or the thesis's own prototype) would: ``np.dot``, ``np.linalg.inv``,
full matrices; the predict (:class:`LeanPredict`) keeps A and W preallocated and fills their
changing blocks, as lean as plain code gets. They compute the same numbers as the filter
(benchmarks/estimator_speed.py checks that before timing).
"""

from __future__ import annotations

import math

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


class LeanPredict:
    """Textbook predict ``x⁻ = f(x, u)``, ``P⁻ = A P Aᵀ + W Q Wᵀ``, as lean as plain code gets.

    A and W are preallocated (their constant entries set once) and their changing blocks are
    filled from the plain formulas each call; then the two products, nothing else (no
    symmetrisation). ``n`` = 10 (thesis) or 16 (model bias: ``ω = ω̃ − b_g``, ``f = f̃ − b_a``,
    ∂/∂b_g = −W_q, ∂/∂b_a = −R dt; Q then carries the bias random walks).

    With ``textbook=True`` the blocks come from the vector formulas (``np.cross``, ``np.outer``, a
    skew matrix, numpy's norm) as a textbook writes them: the "lean plain" predict issue 16
    measured at ≈ 43 µs. The default builds them from the state's floats (``tolist``), which is
    leaner still and is the reference the filter's ratio is reported against.
    """

    def __init__(self, n=10, textbook=False):
        self.n = n
        self.textbook = textbook
        self.A = np.eye(n)
        self.W = np.zeros((n, n - 4))
        self.W[range(10, n), range(6, n - 4)] = 1.0

    def __call__(self, x, P, gyro, accel, dt, Q):
        A, W = self.A, self.W
        if self.n == 16:
            gyro, accel = gyro - x[10:13], accel - x[13:16]
        if self.textbook:
            q = x[6:10]
            dq, J = delta_quat_jacobian(gyro * dt)
            w, vec = q[0], q[1:]
            dra_dq = np.hstack([
                (2 * w * accel + 2 * np.cross(vec, accel)).reshape(3, 1),
                2 * np.dot(vec, accel) * np.eye(3) + 2 * np.outer(vec, accel) - 2 * np.outer(accel, vec)
                - 2 * w * skew(accel),
            ])
        else:
            q = x[6:10].tolist()
            dq, J = lean_delta_quat_jacobian(*(gyro * dt).tolist())
            dra_dq = lean_rotated_force_jacobian(q, accel.tolist())
        C = dcm(q)
        QL = quat_left(q)
        x_new = x.copy()
        x_new[0:3] = x[0:3] + x[3:6] * dt
        x_new[3:6] = x[3:6] + (np.dot(C, accel) + G_NED) * dt
        x_new[6:10] = np.dot(QL, dq)
        A[0, 3] = A[1, 4] = A[2, 5] = dt
        A[3:6, 6:10] = dra_dq * dt
        A[6:10, 6:10] = quat_right(dq)
        W[3:6, 0:3] = C * dt
        W[6:10, 3:6] = np.dot(QL, J) * dt
        if self.n == 16:
            A[3:6, 13:16] = -W[3:6, 0:3]
            A[6:10, 10:13] = -W[6:10, 3:6]
        return x_new, np.dot(np.dot(A, P), A.T) + np.dot(np.dot(W, Q), W.T)


def lean_rotated_force_jacobian(q, f):
    """∂(R(q) f)/∂q (3×4) from the floats of q and f."""
    w, qx, qy, qz = q
    ax, ay, az = f
    vf = qx * ax + qy * ay + qz * az
    return 2 * np.array([
        [w * ax + qy * az - qz * ay, vf, qx * ay - qy * ax + w * az, qx * az - qz * ax - w * ay],
        [w * ay + qz * ax - qx * az, qy * ax - qx * ay - w * az, vf, qy * az - qz * ay + w * ax],
        [w * az + qx * ay - qy * ax, qz * ax - qx * az + w * ay, qz * ay - qy * az - w * ax, vf],
    ])


def lean_delta_quat_jacobian(px, py, pz):
    """:func:`delta_quat_jacobian` from the three floats of φ, with ``math`` instead of numpy scalars."""
    n2 = px * px + py * py + pz * pz
    if n2 < 1e-4:
        c, s, hw, k = 1 - n2 / 8 + n2 * n2 / 384, 0.5 - n2 / 48 + n2 * n2 / 3840, 0.25 - n2 / 96, -1 / 24 + n2 / 960
    else:
        n = math.sqrt(n2)
        c, sn = math.cos(n / 2), math.sin(n / 2)
        s, hw, k = sn / n, sn / (2 * n), (c * n / 2 - sn) / (n2 * n)
    dq = np.array([c, s * px, s * py, s * pz])
    J = np.array([[-hw * px, -hw * py, -hw * pz],
                  [s + k * px * px, k * px * py, k * px * pz],
                  [k * py * px, s + k * py * py, k * py * pz],
                  [k * pz * px, k * pz * py, s + k * pz * pz]])
    return dq, J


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
