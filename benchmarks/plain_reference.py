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


def left_jacobian(phi):
    """SO(3)'s left Jacobian ``I + a [φ]× + b [φ]×²`` as a textbook writes it."""
    n = np.linalg.norm(phi)
    if n < 1e-2:
        a, b = 0.5 - n**2 / 24 + n**4 / 720, 1 / 6 - n**2 / 120 + n**4 / 5040
    else:
        a, b = (1 - np.cos(n)) / n**2, (n - np.sin(n)) / n**3
    K = skew(phi)
    return np.eye(3) + a * K + b * np.dot(K, K)


class LeanErrorPredict:
    """Model bias's predict over the error state ``[δp, δv, δθ (NED), δb_g, δb_a]`` (15 states), textbook
    form: x moves as in :class:`LeanPredict`; ``A[3:6, 6:9] = −[C f dt]×``, ``A[3:6, 12:15] = −C dt``,
    ``A[6:9, 9:12] = −C J_l(ω dt) dt``; W's IMU columns ``C dt`` and ``C J_l dt``, unit columns for the biases."""

    def __init__(self, n=16):
        self.A = np.eye(n - 1)
        self.W = np.zeros((n - 1, n - 4))
        self.W[range(9, n - 1), range(6, n - 4)] = 1.0

    def __call__(self, x, P, gyro, accel, dt, Q):
        A, W = self.A, self.W
        omega, f = gyro - x[10:13], accel - x[13:16]
        C = dcm(x[6:10])
        dq, _ = delta_quat_jacobian(omega * dt)
        x_new = x.copy()
        x_new[0:3] = x[0:3] + x[3:6] * dt
        x_new[3:6] = x[3:6] + (np.dot(C, f) + G_NED) * dt
        x_new[6:10] = np.dot(quat_left(x[6:10]), dq)
        CJ = np.dot(C, left_jacobian(omega * dt)) * dt
        A[0, 3] = A[1, 4] = A[2, 5] = dt
        A[3:6, 6:9] = -skew(np.dot(C, f) * dt)
        A[3:6, 12:15] = -C * dt
        A[6:9, 9:12] = -CJ
        W[3:6, 0:3] = C * dt
        W[6:9, 3:6] = CJ
        return x_new, np.dot(np.dot(A, P), A.T) + np.dot(np.dot(W, Q), W.T)


def error_state_update(x, P, z, h, H, R):
    """Textbook update of model bias's error state: ``δx = K (z − h)``, ``q ← δq(δθ) ⊗ q``, the
    other states plus their error, Joseph-form P with its attitude rows turned by ``J_l(δθ)``."""
    S = np.dot(np.dot(H, P), H.T) + R
    K = np.dot(np.dot(P, H.T), np.linalg.inv(S))
    dx = np.dot(K, z - h)
    L = np.eye(len(dx)) - np.dot(K, H)
    P_new = np.dot(np.dot(L, P), L.T) + np.dot(np.dot(K, R), K.T)
    G = np.eye(len(dx))
    G[6:9, 6:9] = left_jacobian(dx[6:9])
    P_new = np.dot(np.dot(G, P_new), G.T)
    dq, _ = delta_quat_jacobian(dx[6:9])
    x_new = np.concatenate([x[:6] + dx[:6], np.dot(quat_right(x[6:10]), dq), x[10:] + dx[9:]])
    return x_new, 0.5 * (P_new + P_new.T)


def gps_error_update(x, P, z, sigma_xy, sigma_z):
    H = np.hstack([np.eye(3), np.zeros((3, len(x) - 4))])
    R = np.diag([sigma_xy**2, sigma_xy**2, sigma_z**2])
    return error_state_update(x, P, z, x[0:3], H, R)


def sonar_tilt_error_update(x, P, range_m, sigma):
    """Model bias's sonar, slant range ``−p_d / c_d`` with c the body z axis in NED (C's third
    column, ``c_d = R₃₃``); a NED rotation δθ turns c by ``δθ × c``, so ``∂c_d/∂δθ = (c_e, −c_n, 0)``."""
    p_d = x[2]
    c = dcm(x[6:10])[:, 2]
    H = np.zeros((1, len(x) - 1))
    H[0, 2] = -1.0 / c[2]
    H[0, 6:9] = p_d / c[2] ** 2 * np.array([c[1], -c[0], 0.0])
    return error_state_update(x, P, np.array([range_m]), np.array([-p_d / c[2]]), H, np.array([[sigma**2]]))
