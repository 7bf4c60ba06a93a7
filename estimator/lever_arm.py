"""Lever arms: a sensor mounted at ``r_frd`` (m, body FRD, from the IMU/vehicle reference point).

A GPS antenna or a sonar off the reference point sees the vehicle's position plus the arm turned
into NED, ``C_bn(q) r``. This module gives that vector and its Jacobian with respect to the
quaternion, for the measurement models (estimator/measurements/gps_position.py, sonar_height.py).
"""

from __future__ import annotations

import numpy as np


def rotated_arm(q: np.ndarray, r_frd) -> tuple[np.ndarray, np.ndarray]:
    """``(C_bn(q) r, ∂(C_bn(q) r)/∂q)``: the arm in NED (3,) and its (3, 4) Jacobian.

    ``C_bn(q) r`` is taken in its homogeneous quadratic form (as estimator/quaternion.quat_to_dcm),
    so the Jacobian is exact also off the unit sphere: with ``q = [w, v]``,
    ``∂/∂w = 2 (w r + v × r)`` and ``∂/∂v = 2 ((v·r) I + v rᵀ − r vᵀ − w [r]×)``.
    """
    w, x, y, z = (float(c) for c in q)
    v = np.array([x, y, z])
    r = np.asarray(r_frd, dtype=float)
    vxr = np.cross(v, r)
    arm = (w * w - v @ v) * r + 2.0 * (v @ r) * v + 2.0 * w * vxr
    skew_r = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
    jac = np.empty((3, 4))
    jac[:, 0] = 2.0 * (w * r + vxr)
    jac[:, 1:] = 2.0 * ((v @ r) * np.eye(3) + np.outer(v, r) - np.outer(r, v) - w * skew_r)
    return arm, jac
