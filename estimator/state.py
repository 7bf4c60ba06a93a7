"""State layouts of the two models.

``thesis`` (2.11): ``x = [p_n p_e p_d, v_n v_e v_d, q_w q_x q_y q_z]`` (10 states).
``bias``: the same followed by gyro bias (rad/s) and accelerometer bias (m/s²), body FRD
(16 states). Bias is subtracted from the raw IMU: ``ω = ω̃ − b_g``, ``f = f̃ − b_a``.
"""

from __future__ import annotations

from dataclasses import dataclass

POS = slice(0, 3)
VEL = slice(3, 6)
QUAT = slice(6, 10)
GYRO_BIAS = slice(10, 13)
ACCEL_BIAS = slice(13, 16)
POS_D = 2
Q_W = 6


@dataclass(frozen=True, slots=True)
class StateLayout:
    """Which states a model carries."""

    name: str
    size: int
    has_bias: bool


THESIS = StateLayout("thesis", 10, False)
BIAS = StateLayout("bias", 16, True)
LAYOUTS = {"thesis": THESIS, "bias": BIAS}
