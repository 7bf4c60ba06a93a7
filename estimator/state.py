"""State layouts of the two models.

``thesis`` (2.11): ``x = [p_n p_e p_d, v_n v_e v_d, q_w q_x q_y q_z]`` (10 states).
``bias``: the same followed by gyro bias (rad/s) and accelerometer bias (m/s²), body FRD
(16 states). Bias is subtracted from the raw IMU: ``ω = ω̃ − b_g``, ``f = f̃ − b_a``.
``bias`` with 3-axis magnetometer fusion (:data:`BIAS_MAG3`, 22 states): then the earth's field
in NED and the magnetometer's body-frame bias (hard iron), gauss, as in PX4 ekf2. Those six are
constant between updates (random walks): the predict carries them without a Jacobian of their own.
"""

from __future__ import annotations

from dataclasses import dataclass

POS = slice(0, 3)
VEL = slice(3, 6)
QUAT = slice(6, 10)
GYRO_BIAS = slice(10, 13)
ACCEL_BIAS = slice(13, 16)
EARTH_FIELD = slice(16, 19)
MAG_BIAS = slice(19, 22)
POS_D = 2
Q_W = 6


@dataclass(frozen=True, slots=True)
class StateLayout:
    """Which states a model carries."""

    name: str
    size: int
    has_bias: bool
    has_mag_field: bool = False

    @property
    def kinematic_size(self) -> int:
        """States the strapdown propagation moves (the rest are constant between updates)."""
        return EARTH_FIELD.start if self.has_mag_field else self.size


THESIS = StateLayout("thesis", 10, False)
BIAS = StateLayout("bias", 16, True)
BIAS_MAG3 = StateLayout("bias", 22, True, True)
LAYOUTS = {"thesis": THESIS, "bias": BIAS}
MAG_FUSIONS = ("heading", "3axis")


def layout_for(model: str, mag_fusion: str = "heading") -> StateLayout:
    """The layout of ``model``; model ``bias`` with ``mag_fusion`` "3axis" adds the field states.

    Raises ValueError for an unknown model or magnetometer fusion (the thesis fuses heading only).
    """
    if model not in LAYOUTS:
        raise ValueError(f"unknown model {model!r}; expected one of {sorted(LAYOUTS)}")
    if mag_fusion not in MAG_FUSIONS or (mag_fusion == "3axis" and model != "bias"):
        raise ValueError(f"magnetometer fusion {mag_fusion!r} is not available for model {model!r}")
    return BIAS_MAG3 if mag_fusion == "3axis" else LAYOUTS[model]
