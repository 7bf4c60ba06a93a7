"""3-axis magnetometer: the earth's field turned into the body frame plus the body-frame bias.

``h(x) = C_bn(q)ᵀ E + b`` (gauss, body FRD), with ``E`` the earth-field states (NED) and ``b``
the magnetometer bias states (hard iron) of layout ``BIAS_MAG3``, as PX4 ekf2's 3-axis fusion.
The field alone cannot tell a yaw error from a turned earth field, so the field's declination
is observed too (estimator/measurements/mag_declination.py, the WMM's value at the origin), as
ekf2 does. Not in the thesis (it fuses the tilt-compensated heading, estimator/measurements/mag_yaw.py).
"""

from __future__ import annotations

import numpy as np

from mavnav.estimator.lever_arm import rotated_arm
from mavnav.estimator.params import FilterParams
from mavnav.estimator.state import EARTH_FIELD, MAG_BIAS, QUAT

_CONJUGATE = np.array([1.0, -1.0, -1.0, -1.0])


def is_linear() -> bool:
    """No: the field turns with q."""
    return False


def _body_field(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(C_bn(q)ᵀ E, ∂/∂q)``: ``C_bn(q)ᵀ = C_bn(q*)`` with ``q* = [w, −v]``, so the arm rotation of
    estimator/lever_arm.py gives both, its Jacobian's vector columns negated by the chain rule."""
    field, jac_conj = rotated_arm(x[QUAT] * _CONJUGATE, x[EARTH_FIELD])
    return field, jac_conj * _CONJUGATE


def predict(x: np.ndarray) -> np.ndarray:
    return _body_field(x)[0] + x[MAG_BIAS]


def jacobian(x: np.ndarray, n: int) -> np.ndarray:
    """``∂h/∂q`` (3×4), ``∂h/∂E = C_bn(q)ᵀ``, ``∂h/∂b = I``; zero elsewhere."""
    _, jac_q = _body_field(x)
    H = np.zeros((3, n))
    H[:, QUAT] = jac_q
    H[:, EARTH_FIELD] = _dcm_transpose(x)
    H[:, MAG_BIAS] = np.eye(3)
    return H


def _dcm_transpose(x: np.ndarray) -> np.ndarray:
    """``C_bn(q)ᵀ`` in the same homogeneous form (exact off the unit sphere, as the Jacobian needs)."""
    q_conj = x[QUAT] * _CONJUGATE
    return np.column_stack([rotated_arm(q_conj, e)[0] for e in np.eye(3)])


def noise(params: FilterParams) -> np.ndarray:
    return np.eye(3) * params.mag_field_sigma_g ** 2
