"""The status record every predict and fusion returns; logs, health, plots and tests read it."""

from __future__ import annotations

from typing import NamedTuple


class FusionStatus(NamedTuple):
    """Outcome of one measurement update (a NamedTuple: immutable and cheap to build).

    Attributes
    ----------
    sensor : str
        ``gps_pos``, ``gps_vel``, ``sonar``, ``baro``, ``mag``.
    t_us : int
        Time of the measurement, µs.
    innovation : tuple of m floats
        ``z − h(x⁻)`` in the measurement's unit (NaN when refused before it was computed).
    innovation_var : tuple of m floats
        Diagonal of ``S = H P Hᵀ + R``. Tuples, not arrays, so a status is immutable throughout.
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
    innovation: tuple[float, ...]
    innovation_var: tuple[float, ...]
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
