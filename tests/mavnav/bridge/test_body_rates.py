"""ODOMETRY and ATTITUDE_QUATERNION body rates are the gyro less the estimated bias (FRD, rad/s)."""

import numpy as np
import pytest

from mavnav.drivers.samples import ImuSample
from mavnav.estimator.state import GYRO_BIAS
from tests.mavnav.bridge.harness import IMU_PERIOD_US, G, drive, gcs_bridge

GYRO_RAD_S = (0.10, -0.20, 0.30)
BIAS_RAD_S = (0.01, 0.02, -0.03)


def test_body_rates_are_gyro_minus_bias(tmp_path):
    with gcs_bridge(tmp_path) as (gcs, _, clock, bridge):
        drive(bridge, clock, 1.5, peers=[gcs])
        gcs.drain(0.2)
        ekf = bridge.ekf
        ekf.x = ekf.x.copy()
        ekf.x[GYRO_BIAS] = BIAS_RAD_S
        gcs.received.clear()
        t0 = clock.now_us()
        for k in range(1, 200):                     # 0.25 s of a slow spin, no GPS: the bias stays put
            clock.set_us(t0 + round(k * IMU_PERIOD_US))
            bridge.on_imu(ImuSample(clock.now_us(), GYRO_RAD_S, (0.0, 0.0, -G), (0.18, -0.07, -0.14), 91_300.0,
                                    25.0, 5.0))
        gcs.drain(0.3)
        odom, att = gcs.of("ODOMETRY"), gcs.of("ATTITUDE_QUATERNION")
        assert len(odom) >= 5 and len(att) >= 10
        np.testing.assert_allclose(ekf.x[GYRO_BIAS], BIAS_RAD_S, atol=1e-3)   # the mag updates move it a little
        expected = np.subtract(GYRO_RAD_S, BIAS_RAD_S)     # a sign error would be 0.02-0.06 rad/s off
        for o in odom[-3:]:
            assert [o.rollspeed, o.pitchspeed, o.yawspeed] == pytest.approx(list(expected), abs=1e-3)
        for a in att[-3:]:
            assert [a.rollspeed, a.pitchspeed, a.yawspeed] == pytest.approx(list(expected), abs=1e-3)
