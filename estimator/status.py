"""The status record every predict and fusion returns; logs, health, plots and tests read it."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class FusionStatus(NamedTuple):
    """Outcome of one measurement update (a NamedTuple: immutable and cheap to build).

    Attributes
    ----------
    sensor : str
        ``gps_pos``, ``gps_vel``, ``sonar``, ``baro``, ``mag``.
    t_us : int
        Time of the measurement, µs.
    innovation : (m,) array
        ``z − h(x⁻)`` in the measurement's unit.
    innovation_var : (m,) array
        Diagonal of ``S = H P Hᵀ + R``.
    test_ratio : float
        Normalised innovation squared divided by the gate threshold; > 1 fails the gate
        (computed with the gate off too, as a health figure).
    fused : bool
        Whether the state changed.
    reason : str
        Why not fused (``gate``, ``non-finite``, ``not initialised``...), or ``reset`` when the
        measurement reset the state after a gate timeout.
    """

    sensor: str
    t_us: int
    innovation: np.ndarray
    innovation_var: np.ndarray
    test_ratio: float
    fused: bool
    reason: str = ""


class PredictStatus(NamedTuple):
    """Outcome of one predict step: ``ok`` False with a reason when the IMU input was refused.

    A NamedTuple, not a dataclass: one is built per IMU sample (819.2 Hz) and this is 5× cheaper.
    """

    t_us: int
    dt_s: float
    ok: bool
    reason: str = ""
