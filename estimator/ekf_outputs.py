"""The filter's outputs (a mixin of :class:`mavnav.estimator.ekf.Ekf`): state slices as fresh arrays
and the pose/velocity covariances MAVLink ODOMETRY carries."""

from __future__ import annotations

import numpy as np

from mavnav.estimator import covariance
from mavnav.estimator.quaternion import euler_from_quat
from mavnav.estimator.state import GYRO_BIAS, POS, QUAT, VEL


class EkfOutputs:
    """Read-only views of the Ekf's x and P, in the frames and units their names say."""

    @property
    def position_ned(self) -> np.ndarray:
        return self.x[POS].copy()

    @property
    def velocity_ned(self) -> np.ndarray:
        return self.x[VEL].copy()

    @property
    def quaternion(self) -> np.ndarray:
        return self.x[QUAT].copy()

    @property
    def euler(self) -> np.ndarray:
        return euler_from_quat(self.x[QUAT])

    @property
    def body_rate_frd(self) -> np.ndarray:
        """Last gyro reading less the estimated bias, rad/s."""
        gyro = np.array(self._gyro)
        return gyro - self.x[10:13] if self.layout.has_bias else gyro

    def pose_covariance(self) -> np.ndarray:
        """6×6 covariance of ``[p_n, p_e, p_d, roll, pitch, yaw]`` (m², rad²), via ∂euler/∂q (∂q/∂δθ for model bias)."""
        return covariance.pose_covariance(self.x, self.P)

    def velocity_covariance(self) -> np.ndarray:
        """6×6 covariance of ``[v_n, v_e, v_d, p, q, r]`` (m²/s², rad²/s²): body rates from gyro noise + bias."""
        gyro_bias = self.layout.cov_slice(GYRO_BIAS) if self.layout.has_bias else None
        return covariance.velocity_covariance(self.P, self.params.gyro_sigma_rad_s, gyro_bias)
