"""GPS position (thesis (2.15)): ``h(x) = p`` in local NED, metres."""

from __future__ import annotations

import numpy as np

from mavnav.estimator.params import FilterParams
from mavnav.estimator.state import POS


def is_linear() -> bool:
    """``h(x) = H x`` with a constant H (the filter then caches H)."""
    return True


def predict(x: np.ndarray) -> np.ndarray:
    return x[POS].copy()


def jacobian(x: np.ndarray, n: int) -> np.ndarray:
    H = np.zeros((3, n))
    H[0, 0] = H[1, 1] = H[2, 2] = 1.0
    return H


def noise(params: FilterParams) -> np.ndarray:
    return np.diag([params.gps_xy_sigma_m ** 2, params.gps_xy_sigma_m ** 2, params.gps_z_sigma_m ** 2])
