"""Lever arms of the GPS antenna and the sonar: the arm, the models' Jacobians, and the filter."""

import math

import numpy as np
import pytest

from mavnav.estimator.ekf import Ekf, EkfOptions
from mavnav.estimator.lever_arm import rotated_arm
from mavnav.estimator.measurements import gps_position, gps_velocity, sonar_height
from mavnav.estimator.quaternion import quat_from_euler, quat_to_dcm
from tests.estimator.helpers import numeric_jacobian, random_state

ARM = (0.30, -0.12, -0.25)          # 30 cm forward, 12 cm left, 25 cm up (an antenna on a mast)


def test_the_arm_is_c_bn_times_r_and_its_jacobian_is_exact():
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.normal(size=4) * rng.uniform(0.5, 1.5)            # off the unit sphere too
        arm, jac = rotated_arm(q, ARM)
        np.testing.assert_allclose(arm, quat_to_dcm(q) @ np.array(ARM), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(jac, numeric_jacobian(lambda qq: rotated_arm(qq, ARM)[0], q), rtol=1e-6,
                                   atol=1e-8)


@pytest.mark.parametrize("n", [10, 16])
@pytest.mark.parametrize("tilt", [False, True])
def test_model_jacobians_with_lever_arms_match_central_differences(n, tilt):
    rng = np.random.default_rng(11)
    for _ in range(10):
        x0 = random_state(rng, n)
        x0[2] = -abs(x0[2]) - 1.0                                   # above the ground
        np.testing.assert_allclose(gps_position.jacobian(x0, n, ARM),
                                   numeric_jacobian(lambda x: gps_position.predict(x, ARM), x0), rtol=1e-6, atol=1e-7)
        gyro = tuple(rng.normal(size=3))
        np.testing.assert_allclose(gps_velocity.jacobian(x0, n, ARM, gyro),
                                   numeric_jacobian(lambda x, g=gyro: gps_velocity.predict(x, ARM, g), x0), rtol=1e-6,
                                   atol=1e-7)
        q = quat_from_euler(*rng.uniform(-0.5, 0.5, 2), rng.uniform(-3, 3))   # the sonar looks down-ish
        x0[6:10] = q
        np.testing.assert_allclose(sonar_height.jacobian(x0, n, tilt, ARM),
                                   numeric_jacobian(lambda x: sonar_height.predict(x, tilt, ARM), x0),
                                   rtol=1e-6, atol=1e-7)


def test_without_an_arm_the_models_are_unchanged():
    assert gps_position.is_linear() and gps_position.is_linear((0.0, 0.0, 0.0))
    assert not gps_position.is_linear(ARM) and not sonar_height.is_linear(False, ARM)
    x = random_state(np.random.default_rng(2), 16)
    np.testing.assert_array_equal(gps_position.predict(x, (0.0, 0.0, 0.0)), gps_position.predict(x))
    assert sonar_height.predict(x, True, (0.0, 0.0, 0.0))[0] == sonar_height.predict(x, True)[0]


def test_hand_computed_arms():
    x = np.zeros(10)
    x[0:3] = (1.0, 2.0, -3.0)
    x[6:10] = quat_from_euler(0.0, 0.0, math.pi / 2)               # facing east: forward is east
    np.testing.assert_allclose(gps_position.predict(x, (1.0, 0.0, 0.0)), [1.0, 3.0, -3.0], atol=1e-12)
    assert sonar_height.predict(x, False, (0.0, 0.0, 0.5))[0] == pytest.approx(2.5)   # sonar 0.5 m below
    # yawing at 1 rad/s, an antenna 1 m forward moves 1 m/s to the vehicle's right: south when facing east
    np.testing.assert_allclose(gps_velocity.predict(x, (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)), [-1.0, 0.0], atol=1e-12)


def test_the_filter_puts_the_reference_point_not_the_antenna_at_the_gps_position():
    """A vehicle facing east with the antenna 1 m forward: its fixes are 1 m east of the vehicle."""
    truth = np.array([0.0, 0.0, -2.0])
    antenna = truth + np.array([0.0, 1.0, 0.0])
    for arm, expected in (((1.0, 0.0, 0.0), truth), ((0.0, 0.0, 0.0), antenna)):
        ekf = Ekf(EkfOptions(gps_offset_frd_m=arm))
        ekf.initialize([0.0, 0.0, -2.0], [0.0, 0.0, 0.0], quat_from_euler(0.0, 0.0, math.pi / 2))
        for k in range(200):
            ekf.fuse_gps_position(antenna, k * 100_000)
        np.testing.assert_allclose(ekf.position_ned, expected, atol=0.05)
