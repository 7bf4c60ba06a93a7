"""IMU saturation: coast through the episode and widen the filter (see mavnav/pipeline.py).

A sample with an axis at full scale is wrong by an unknown amount (the true value is larger), so
the filter coasts through the episode — holding attitude and velocity, fed the IMU reading of a
vehicle that does exactly that — and is made at least as uncertain as the episode could have
made it: attitude σ growing at ``SAT_ATT_RATE_RAD_S`` and velocity σ at ``SAT_VEL_RATE_M_S2``
per second of it (position σ as its integral), up to caps, so that the GPS and magnetometer
updates after it pull the state back within seconds instead of being refused by the gate while
the estimate diverges. The episode lasts until ``SAT_HOLD_US`` without a saturated sample.
"""

from __future__ import annotations

import numpy as np

from mavnav.drivers.samples import ImuSample
from mavnav.estimator.conventions import STANDARD_GRAVITY_M_S2
from mavnav.estimator.quaternion import quat_to_dcm
from mavnav.estimator.state import ACCEL_BIAS, GYRO_BIAS, QUAT

# How uncertain a saturation episode makes the filter, per second of it, and where that stops.
# Modest on purpose: the filter coasts through the episode, so what it may miss is the motion the
# clipping hid; wide attitude/velocity/position variances let GPS altitude noise and mag noise
# through during the coast, and in hover the tilt error then hides in the accelerometer bias.
SAT_ATT_RATE_RAD_S = 0.5
SAT_VEL_RATE_M_S2 = 2.0
SAT_ATT_CAP_RAD = 0.1
SAT_VEL_CAP_M_S = 10.0
SAT_POS_CAP_M = 100.0
# The samples between clipped ones in a shake are no better (only their peaks stayed in range):
# the whole episode is coasted, and it ends after this long without a saturated sample.
SAT_HOLD_US = 100_000


class SaturationCoast:
    """The saturation episode of one pipeline: when it started, when it was last seen."""

    def __init__(self) -> None:
        self.since_us: int | None = None     # start of the episode, if in one
        self._last_saturated_us = 0

    def update(self, sample: ImuSample) -> bool:
        """Feed one sample; True while in an episode (coast)."""
        if sample.saturated:
            self._last_saturated_us = sample.t_us
            if self.since_us is None:
                self.since_us = sample.t_us
        elif self.since_us is not None and sample.t_us - self._last_saturated_us > SAT_HOLD_US:
            self.since_us = None
        return self.since_us is not None


def coast_inputs(ekf) -> tuple[list[float], list[float]]:
    """The IMU reading (gyro rad/s, accel m/s²) of a vehicle holding its attitude and velocity, as
    the filter sees it (its biases included): what a clipped sample is replaced by."""
    gyro_bias, accel_bias = (ekf.x[GYRO_BIAS], ekf.x[ACCEL_BIAS]) if ekf.layout.has_bias else ((0.0,) * 3,) * 2
    f_body = quat_to_dcm(ekf.x[QUAT]).T @ np.array([0.0, 0.0, -STANDARD_GRAVITY_M_S2])
    return [float(b) for b in gyro_bias], [float(f + b) for f, b in zip(f_body, accel_bias, strict=True)]


def widen_for_saturation(ekf, since_us: int, t_us: int, dt_s: float) -> None:
    """Make the filter as uncertain as an episode of ``t_us − since_us`` (+ this step) could have."""
    tau = (t_us - since_us) / 1e6 + dt_s
    ekf.widen(min(SAT_ATT_CAP_RAD, SAT_ATT_RATE_RAD_S * tau), min(SAT_VEL_CAP_M_S, SAT_VEL_RATE_M_S2 * tau),
              min(SAT_POS_CAP_M, 0.5 * SAT_VEL_RATE_M_S2 * tau * tau))
