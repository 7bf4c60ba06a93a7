"""Barometric height above the origin: ``h(x) = −p_d`` (thesis ``p_dBar = h0 − p_d`` minus h0).

The ICAO standard atmosphere ((2.9), (2.10)) turns pressure into height above the reference
pressure measured at the origin's altitude h0.
"""

from __future__ import annotations

import numpy as np

from mavnav.estimator.params import FilterParams
from mavnav.estimator.state import POS_D

ISA_T0_K = 288.15
ISA_LAPSE_K_M = 0.0065
ISA_EXPONENT = 8.3144598 * ISA_LAPSE_K_M / (9.80665 * 0.0289644)  # R·L/(g·M) ≈ 0.1903


def height_above_reference(pressure_pa: float, reference_pa: float) -> float:
    """ISA height of ``pressure_pa`` above the level where the pressure is ``reference_pa``, m."""
    return ISA_T0_K / ISA_LAPSE_K_M * (1.0 - (pressure_pa / reference_pa) ** ISA_EXPONENT)


def pressure_at_height(height_m: float, reference_pa: float) -> float:
    """Inverse of :func:`height_above_reference` (for simulation and tests)."""
    return reference_pa * (1.0 - height_m * ISA_LAPSE_K_M / ISA_T0_K) ** (1.0 / ISA_EXPONENT)


def is_linear() -> bool:
    """``h(x) = H x`` with a constant H (the filter then caches H)."""
    return True


def predict(x: np.ndarray) -> np.ndarray:
    return np.array([-x[POS_D]])


def jacobian(x: np.ndarray, n: int) -> np.ndarray:
    H = np.zeros((1, n))
    H[0, POS_D] = -1.0
    return H


def noise(params: FilterParams) -> np.ndarray:
    return np.array([[params.baro_sigma_m ** 2]])
