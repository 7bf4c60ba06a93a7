"""GPS position (thesis (2.15)): ``h(x) = p`` in local NED, metres; with the antenna at
``offset_frd_m`` from the reference point (a lever arm), ``h(x) = p + C_bn(q) r``."""

from __future__ import annotations

import numpy as np

from mavnav.estimator.lever_arm import rotated_arm
from mavnav.estimator.params import FilterParams
from mavnav.estimator.state import POS, QUAT

NO_OFFSET = (0.0, 0.0, 0.0)


def is_linear(offset_frd_m=NO_OFFSET) -> bool:
    """``h(x) = H x`` with a constant H (the filter then caches H): only without a lever arm."""
    return not any(offset_frd_m)


def predict(x: np.ndarray, offset_frd_m=NO_OFFSET) -> np.ndarray:
    if not any(offset_frd_m):
        return x[POS].copy()
    return x[POS] + rotated_arm(x[QUAT], offset_frd_m)[0]


def jacobian(x: np.ndarray, n: int, offset_frd_m=NO_OFFSET) -> np.ndarray:
    H = np.zeros((3, n))
    H[0, 0] = H[1, 1] = H[2, 2] = 1.0
    if any(offset_frd_m):
        H[:, QUAT] = rotated_arm(x[QUAT], offset_frd_m)[1]
    return H


def noise(params: FilterParams) -> np.ndarray:
    return np.diag([params.gps_xy_sigma_m ** 2, params.gps_xy_sigma_m ** 2, params.gps_z_sigma_m ** 2])
