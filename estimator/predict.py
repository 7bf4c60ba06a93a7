"""Strapdown propagation (thesis (2.13)/(2.14)) and its covariance step.

With the IMU as the input ``u = (ω̃, f̃)`` and its noise ``w = (w_f, w_ω)`` (per-sample σ):

- ``p ← p + v dt``
- ``v ← v + (R(q) f + gⁿ) dt`` with ``gⁿ = [0, 0, +g]`` (specific force; SPEC.md §3 erratum)
- ``q ← q ⊗ Δq(ω dt)``, ``Δq(φ) = [cos(|φ|/2), sin(|φ|/2) φ/|φ|]``
- model ``bias``: ``ω = ω̃ − b_g``, ``f = f̃ − b_a``; the biases are random walks.

``P⁻ = A P Aᵀ + W Q Wᵀ`` with ``A = ∂f/∂x`` and ``W = ∂f/∂w`` in closed form and
``Q = diag(σ_f², σ_ω², σ_bg² dt, σ_ba² dt)``.

:func:`propagate` is the plain pure function. :class:`Propagator` computes the same numbers
with preallocated matrices and one augmented product ``[A  W√Q] diag(P, I) [A  W√Q]ᵀ``, which
is what the filter runs (about 4× faster than textbook numpy; benchmarks/estimator_speed.py).
Both share :func:`_step`, the float arithmetic of f, A and W.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from mavnav.estimator.conventions import STANDARD_GRAVITY_M_S2
from mavnav.estimator.state import StateLayout

_G = STANDARD_GRAVITY_M_S2


def _delta_quat_and_jacobian(px: float, py: float, pz: float):
    """Δq(φ) and the columns-by-row terms of ∂Δq/∂φ for a rotation vector φ, rad."""
    n2 = px * px + py * py + pz * pz
    if n2 < 1e-4:  # |φ| < 1e-2: series, exact to ~1e-12 (typical |ω dt| at 819 Hz is ~1e-3)
        c = 1.0 - n2 / 8.0 + n2 * n2 / 384.0
        s = 0.5 - n2 / 48.0 + n2 * n2 / 3840.0          # sin(n/2)/n
        hw = 0.25 - n2 / 96.0                           # sin(n/2)/(2n)
        k = -1.0 / 24.0 + n2 / 960.0                    # (cos(n/2) n/2 − sin(n/2))/n³
    else:
        n = math.sqrt(n2)
        c, sn = math.cos(n / 2), math.sin(n / 2)
        s = sn / n
        hw = sn / (2 * n)
        k = (c * n / 2 - sn) / (n2 * n)
    dq = (c, s * px, s * py, s * pz)
    # column j of ∂Δq/∂φ: (−hw φ_j, s e_j + k φ φ_j)
    cols = (
        (-hw * px, s + k * px * px, k * py * px, k * pz * px),
        (-hw * py, k * px * py, s + k * py * py, k * pz * py),
        (-hw * pz, k * px * pz, k * py * pz, s + k * pz * pz),
    )
    return dq, cols


def _step(xs: list, gyro: list, accel: list, dt: float, has_bias: bool):
    """Float core: returns ``(x⁺ as list, dynamic A entries, R·dt (9), G = ∂q⁺/∂ω (12))``.

    The A entries come in the order of :func:`_a_indices`; R·dt and G row-major.
    """
    pn, pe, pd, vn, ve, vd, w, qx, qy, qz = xs[:10]
    gx, gy, gz = gyro
    ax, ay, az = accel
    if has_bias:
        gx, gy, gz = gx - xs[10], gy - xs[11], gz - xs[12]
        ax, ay, az = ax - xs[13], ay - xs[14], az - xs[15]
    ww, xx, yy, zz = w * w, qx * qx, qy * qy, qz * qz
    r00, r01, r02 = ww + xx - yy - zz, 2 * (qx * qy - w * qz), 2 * (qx * qz + w * qy)
    r10, r11, r12 = 2 * (qx * qy + w * qz), ww - xx + yy - zz, 2 * (qy * qz - w * qx)
    r20, r21, r22 = 2 * (qx * qz - w * qy), 2 * (qy * qz + w * qx), ww - xx - yy + zz
    (dw, dx, dy, dz), cols = _delta_quat_and_jacobian(gx * dt, gy * dt, gz * dt)
    x_new = [
        pn + vn * dt, pe + ve * dt, pd + vd * dt,
        vn + (r00 * ax + r01 * ay + r02 * az) * dt,
        ve + (r10 * ax + r11 * ay + r12 * az) * dt,
        vd + (r20 * ax + r21 * ay + r22 * az + _G) * dt,
        w * dw - qx * dx - qy * dy - qz * dz,
        w * dx + qx * dw + qy * dz - qz * dy,
        w * dy - qx * dz + qy * dw + qz * dx,
        w * dz + qx * dy - qy * dx + qz * dw,
    ]
    if has_bias:
        x_new += xs[10:16]
    # ∂(R(q) f)/∂q · dt: ∂/∂w = 2(w f + v×f); ∂/∂v = 2(v·f) I + 2 v fᵀ − 2 f vᵀ − 2 w [f]×
    t = 2 * dt
    vf = qx * ax + qy * ay + qz * az
    a_vals = [
        dt, dt, dt,
        t * (w * ax + qy * az - qz * ay), t * vf, t * (qx * ay - ax * qy + w * az), t * (qx * az - ax * qz - w * ay),
        t * (w * ay + qz * ax - qx * az), t * (qy * ax - ay * qx - w * az), t * vf, t * (qy * az - ay * qz + w * ax),
        t * (w * az + qx * ay - qy * ax), t * (qz * ax - az * qx + w * ay), t * (qz * ay - az * qy - w * ax), t * vf,
        # ∂(q ⊗ Δq)/∂q = Q_R(Δq)
        dw, -dx, -dy, -dz, dx, dw, dz, -dy, dy, -dz, dw, dx, dz, dy, -dx, dw,
    ]
    rdt = [r00 * dt, r01 * dt, r02 * dt, r10 * dt, r11 * dt, r12 * dt, r20 * dt, r21 * dt, r22 * dt]
    # G = Q_L(q) ∂Δq/∂φ dt: each column is q ⊗ (column of ∂Δq/∂φ), times dt
    (a0, b0, c0, d0), (a1, b1, c1, d1), (a2, b2, c2, d2) = cols
    g = [
        dt * (w * a0 - qx * b0 - qy * c0 - qz * d0), dt * (w * a1 - qx * b1 - qy * c1 - qz * d1),
        dt * (w * a2 - qx * b2 - qy * c2 - qz * d2),
        dt * (qx * a0 + w * b0 - qz * c0 + qy * d0), dt * (qx * a1 + w * b1 - qz * c1 + qy * d1),
        dt * (qx * a2 + w * b2 - qz * c2 + qy * d2),
        dt * (qy * a0 + qz * b0 + w * c0 - qx * d0), dt * (qy * a1 + qz * b1 + w * c1 - qx * d1),
        dt * (qy * a2 + qz * b2 + w * c2 - qx * d2),
        dt * (qz * a0 - qy * b0 + qx * c0 + w * d0), dt * (qz * a1 - qy * b1 + qx * c1 + w * d1),
        dt * (qz * a2 - qy * b2 + qx * c2 + w * d2),
    ]
    if has_bias:
        a_vals += [-v for v in rdt]
        a_vals += [-v for v in g]
    return x_new, a_vals, rdt, g


@lru_cache(maxsize=4)
def _a_indices(n: int, has_bias: bool) -> np.ndarray:
    """Flat indices (row-major, n×n) of the entries of A that :func:`_step` fills, in its order."""
    idx = [0 * n + 3, 1 * n + 4, 2 * n + 5]
    idx += [r * n + c for r in range(3, 6) for c in range(6, 10)]
    idx += [r * n + c for r in range(6, 10) for c in range(6, 10)]
    if has_bias:
        idx += [r * n + c for r in range(3, 6) for c in range(13, 16)]
        idx += [r * n + c for r in range(6, 10) for c in range(10, 13)]
    return np.array(idx)


@lru_cache(maxsize=4)
def _w_indices(n: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Flat indices (row-major, n×m) of W's R·dt block and G block."""
    rdt = np.array([r * m + c for r in range(3, 6) for c in range(0, 3)])
    g = np.array([r * m + c for r in range(6, 10) for c in range(3, 6)])
    return rdt, g


def noise_inputs(layout: StateLayout) -> int:
    """Number of noise inputs m (columns of W): 6, or 12 with bias random walks."""
    return 12 if layout.has_bias else 6


def propagate_state_and_jacobians(x: np.ndarray, gyro_rad_s: np.ndarray, accel_m_s2: np.ndarray, dt_s: float,
                                  layout: StateLayout) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``f(x, u)``, ``A = ∂f/∂x`` (n×n) and ``W = ∂f/∂w`` (n×m), fresh arrays."""
    n, m = layout.size, noise_inputs(layout)
    x_list = x.tolist()
    xs, a_vals, rdt, g = _step(x_list, gyro_rad_s.tolist(), accel_m_s2.tolist(), float(dt_s), layout.has_bias)
    xs += x_list[layout.kinematic_size:]          # the field states are constant between updates
    A = np.eye(n)
    A.put(_a_indices(n, layout.has_bias), a_vals)
    W = np.zeros((n, m))
    rdt_idx, g_idx = _w_indices(n, m)
    W.put(rdt_idx, rdt)
    W.put(g_idx, g)
    if layout.has_bias:
        W[range(10, 16), range(6, 12)] = 1.0
    return np.array(xs), A, W


def propagate(x: np.ndarray, P: np.ndarray, gyro_rad_s: np.ndarray, accel_m_s2: np.ndarray, dt_s: float,
              q_diag: np.ndarray, layout: StateLayout) -> tuple[np.ndarray, np.ndarray]:
    """One predict step; returns fresh ``(x⁻, P⁻)`` (P symmetrised), inputs unchanged.

    Parameters
    ----------
    x : (n,) state; P : (n, n) covariance
    gyro_rad_s : (3,) body rate ω̃, rad/s, FRD; accel_m_s2 : (3,) specific force f̃, m/s², FRD
    dt_s : step, s; q_diag : (m,) diagonal of Q from :func:`process_noise_diag`
    """
    x_new, A, W = propagate_state_and_jacobians(x, gyro_rad_s, accel_m_s2, dt_s, layout)
    m = W.shape[1]
    P_new = A @ P @ A.T + (W * q_diag[:m]) @ W.T
    constant = np.arange(layout.kinematic_size, layout.size)
    P_new[constant, constant] += q_diag[m:]          # the field states' random walks (if any)
    return x_new, 0.5 * (P_new + P_new.T)


def process_noise_diag(accel_sigma_m_s2, gyro_sigma_rad_s, gyro_bias_rw: float, accel_bias_rw: float,
                       dt_s: float, layout: StateLayout, earth_field_rw: float = 0.0,
                       mag_bias_rw: float = 0.0) -> np.ndarray:
    """Diagonal of Q: per-sample input variances, then bias random-walk variances over ``dt_s``, then
    (layout with field states) the earth field's and the magnetometer bias's, G²."""
    q = [s * s for s in accel_sigma_m_s2] + [s * s for s in gyro_sigma_rad_s]
    if layout.has_bias:
        q += [gyro_bias_rw * gyro_bias_rw * dt_s] * 3 + [accel_bias_rw * accel_bias_rw * dt_s] * 3
    if layout.has_mag_field:
        q += [earth_field_rw * earth_field_rw * dt_s] * 3 + [mag_bias_rw * mag_bias_rw * dt_s] * 3
    return np.array(q)


class Propagator:
    """:func:`propagate` with preallocated work matrices (the filter's hot path).

    ``P⁻ = M diag(P, Q) Mᵀ`` with ``M = [A  W]``: M and the Q block are kept between calls, and
    one ``put`` writes the entries of A and W that change each step.
    """

    def __init__(self, layout: StateLayout) -> None:
        self.layout = layout
        n, m = layout.kinematic_size, noise_inputs(layout)   # constant states: see _with_constant_states
        self._n = n
        self._q_constant = np.zeros(layout.size - n)
        self._M = np.zeros((n, n + m))
        self._M[:, :n] = np.eye(n)
        if layout.has_bias:
            self._M[range(10, 16), range(n + 6, n + 12)] = 1.0
        self._Pa = np.zeros((n + m, n + m))
        a_idx = _a_indices(n, layout.has_bias)
        w_rdt, w_g = _w_indices(n, m)
        to_m = [(i // n) * (n + m) + i % n for i in a_idx.tolist()]
        to_m += [(i // m) * (n + m) + n + i % m for i in w_rdt.tolist() + w_g.tolist()]
        self._m_idx = np.array(to_m)

    def set_noise(self, q_diag: np.ndarray) -> None:
        """Load Q's diagonal (change it whenever dt or the noise parameters change): the noise
        inputs', then (layouts with constant states) those states' own random-walk variances."""
        n, m = self._n, noise_inputs(self.layout)
        k = min(len(q_diag), m)
        self._Pa[range(n, n + k), range(n, n + k)] = q_diag[:k]
        self._q_constant = np.asarray(q_diag[m:], dtype=float)

    def step(self, x: np.ndarray, P: np.ndarray, gyro: list, accel: list, dt_s: float):
        """Returns fresh ``(x⁻ list, P⁻ array)``; the caller checks the list before keeping it."""
        n = self._n
        xs, a_vals, rdt, g = _step(x.tolist(), gyro, accel, dt_s, self.layout.has_bias)
        M = self._M
        M.put(self._m_idx, a_vals + rdt + g)
        Pa = self._Pa
        Pa[:n, :n] = P[:n, :n]     # the kinematic block (all of P unless there are field states)
        P_new = np.dot(np.dot(M, Pa), M.T)
        P_new = P_new + P_new.T   # not +=: an in-place add of its own transpose makes numpy copy first
        P_new *= 0.5
        if P.shape[0] > n:
            return self._with_constant_states(x, P, xs, P_new)
        return xs, P_new

    def _with_constant_states(self, x: np.ndarray, P: np.ndarray, xs: list, P_kin: np.ndarray):
        """States after the kinematic ones (the magnetic field's) are random walks: x⁺ = x, A = I and
        no input noise, so only their cross-covariance with the kinematic states moves, by that
        block's A: ``P⁺_kc = A P_kc``, ``P⁺_cc = P_cc + Q_c``; no 22-state product."""
        n = self._n
        cross = np.dot(self._M[:, :n], P[:n, n:])
        P_new = np.empty_like(P)
        P_new[:n, :n] = P_kin
        P_new[:n, n:] = cross
        P_new[n:, :n] = cross.T
        P_new[n:, n:] = P[n:, n:]
        k = np.arange(n, P.shape[0])
        P_new[k, k] += self._q_constant
        return xs + x[n:].tolist(), P_new
