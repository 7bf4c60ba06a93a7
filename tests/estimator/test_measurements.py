import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavnav.estimator.alignment import align, level_from_accel
from mavnav.estimator.geodesy import GeoOrigin, geodetic_to_ned, ned_to_geodetic
from mavnav.estimator.measurements import baro_height, gps_position, gps_velocity, mag_yaw, sonar_height
from mavnav.estimator.params import FilterParams
from mavnav.estimator.quaternion import euler_from_quat, quat_from_euler, quat_to_dcm, yaw_from_quat
from tests.estimator.helpers import G, numeric_jacobian, random_state

MODELS = {
    "gps_position": (gps_position.predict, gps_position.jacobian),
    "gps_velocity": (gps_velocity.predict, gps_velocity.jacobian),
    "baro": (baro_height.predict, baro_height.jacobian),
    "mag_yaw": (mag_yaw.predict, mag_yaw.jacobian),
    "sonar": (lambda x: sonar_height.predict(x, False), lambda x, n: sonar_height.jacobian(x, n, False)),
    "sonar_tilt": (lambda x: sonar_height.predict(x, True), lambda x, n: sonar_height.jacobian(x, n, True)),
}


@pytest.mark.parametrize("name", MODELS)
@pytest.mark.parametrize("n", [10, 16])
@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_H_against_central_differences(name, n, seed):
    h, jac = MODELS[name]
    x0 = random_state(np.random.default_rng(seed), n)
    if name == "sonar_tilt" and abs(quat_to_dcm(x0[6:10])[2, 2]) < 0.2:
        x0[6:10] = quat_from_euler(0.3, -0.2, 1.0)  # the beam must see the ground
    np.testing.assert_allclose(jac(x0, n), numeric_jacobian(h, x0), rtol=1e-6, atol=1e-7)


LINEAR = {"gps_position": (gps_position, ()), "gps_velocity": (gps_velocity, ()), "baro": (baro_height, ()),
          "sonar": (sonar_height, (False,))}


@pytest.mark.parametrize("name", LINEAR)
@pytest.mark.parametrize("n", [10, 16])
def test_linear_models_are_H_times_x_with_a_constant_H(name, n):
    model, args = LINEAR[name]
    assert model.is_linear(*args)
    rng = np.random.default_rng(7)
    H = model.jacobian(np.zeros(n), n, *args)
    for _ in range(20):
        x = random_state(rng, n)
        np.testing.assert_array_equal(model.jacobian(x, n, *args), H)
        np.testing.assert_allclose(model.predict(x, *args), H @ x, rtol=1e-14, atol=1e-14)
    assert not mag_yaw.is_linear() and not sonar_height.is_linear(True)


@pytest.mark.parametrize("n", [10, 16])
@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_hot_path_heading_equals_the_quaternion_yaw(n, seed):
    # sonar and magnetometer predict/jacobian are read off predict_and_jacobian (the central-
    # difference test above checks that one formula); the heading also has the quaternion helper
    x = random_state(np.random.default_rng(seed), n)
    assert mag_yaw.predict_and_jacobian(x, n)[0] == pytest.approx(yaw_from_quat(x[6:10]), rel=1e-13, abs=1e-13)


def test_hand_computed_predictions():
    x = np.zeros(16)
    x[0:3], x[3:6] = [1.0, 2.0, -0.7], [0.3, -0.4, 0.1]
    x[6:10] = quat_from_euler(0, 0, math.pi / 2)
    assert mag_yaw.predict(x)[0] == pytest.approx(math.pi / 2)
    np.testing.assert_allclose(gps_position.predict(x), [1.0, 2.0, -0.7])
    np.testing.assert_allclose(gps_velocity.predict(x), [0.3, -0.4])
    assert sonar_height.predict(x, False)[0] == pytest.approx(0.7)
    assert baro_height.predict(x)[0] == pytest.approx(0.7)
    x[6:10] = quat_from_euler(math.radians(30), 0, 0.4)   # 30° roll: slant range 0.7 / cos 30°
    assert sonar_height.predict(x, True)[0] == pytest.approx(0.7 / math.cos(math.radians(30)))
    x[6:10] = quat_from_euler(math.radians(20), math.radians(10), 0)
    assert sonar_height.predict(x, True)[0] == pytest.approx(0.7 / (math.cos(math.radians(20)) *
                                                                    math.cos(math.radians(10))))


def test_noise_matrices_are_variances():
    p = FilterParams(gps_xy_sigma_m=2.0, gps_z_sigma_m=4.0, sonar_sigma_m=0.05, mag_yaw_sigma_rad=0.1)
    np.testing.assert_allclose(np.diag(gps_position.noise(p)), [4.0, 4.0, 16.0])
    assert sonar_height.noise(p)[0, 0] == pytest.approx(0.0025)
    assert mag_yaw.noise(p)[0, 0] == pytest.approx(0.01)


@settings(max_examples=50, deadline=None)
@given(st.floats(-1.2, 1.2), st.floats(-1.2, 1.2), st.floats(-3.1, 3.1), st.floats(-0.5, 0.5))
def test_tilt_compensated_heading_recovers_yaw(roll, pitch, yaw, declination):
    field_ned = np.array([0.22, -0.05, -0.08])  # roughly Sao Carlos: weak, pointing up
    c_bn = quat_to_dcm(quat_from_euler(roll, pitch, yaw))
    mag_body = c_bn.T @ field_ned
    magnetic_yaw = mag_yaw.yaw_from_magnetometer(mag_body, roll, pitch, 0.0)
    expected = yaw - math.atan2(field_ned[1], field_ned[0])   # heading relative to magnetic north
    assert math.remainder(magnetic_yaw - expected, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
    shifted = mag_yaw.yaw_from_magnetometer(mag_body, roll, pitch, declination)
    assert shifted - magnetic_yaw == pytest.approx(declination)


def test_level_and_alignment_from_static_readings():
    q_true = quat_from_euler(0.1, -0.15, 0.7)
    c_bn = quat_to_dcm(q_true)
    accel = c_bn.T @ np.array([0, 0, -G])   # specific force at rest
    roll, pitch = level_from_accel(accel)
    assert (roll, pitch) == (pytest.approx(0.1), pytest.approx(-0.15))
    field = np.array([0.2, 0.0, 0.1])
    np.testing.assert_allclose(euler_from_quat(align(accel, c_bn.T @ field, 0.0)), [0.1, -0.15, 0.7], atol=1e-9)
    assert euler_from_quat(align(accel, None, 0.0))[2] == pytest.approx(0.0, abs=1e-12)


def test_isa_height_round_trip_and_scale():
    p0 = 101325.0
    assert baro_height.height_above_reference(baro_height.pressure_at_height(123.4, p0), p0) == pytest.approx(123.4)
    # ~12 Pa per metre near sea level
    assert baro_height.height_above_reference(p0 - 12.0, p0) == pytest.approx(1.0, rel=0.05)


def test_geodesy_exact_wgs84():
    origin = GeoOrigin(-22.0064, -47.8972, 856.0)
    ned = geodetic_to_ned(origin, -22.0064 + 0.001, -47.8972, 856.0)
    assert ned[0] == pytest.approx(110.7, abs=0.2) and abs(ned[1]) < 1e-6   # 1 mdeg of latitude there
    back = ned_to_geodetic(origin, np.array([100.0, -50.0, -3.0]))
    np.testing.assert_allclose(geodetic_to_ned(origin, *back), [100.0, -50.0, -3.0], atol=1e-6)
    np.testing.assert_allclose(gps_velocity.velocity_from_rmc(2.0, math.pi / 2), [0.0, 2.0], atol=1e-12)
