import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from mavnav.estimator.quaternion import (
    delta_quat,
    euler_from_quat,
    euler_jacobian,
    quat_from_euler,
    quat_left_matrix,
    quat_multiply,
    quat_right_matrix,
    quat_to_dcm,
    wrap_pi,
    yaw_from_quat,
)
from tests.estimator.helpers import numeric_jacobian

angles = st.tuples(st.floats(-3.1, 3.1), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1))


@given(angles)
def test_euler_round_trip(rpy):
    q = quat_from_euler(*rpy)
    assert abs(np.linalg.norm(q) - 1) < 1e-12
    np.testing.assert_allclose(euler_from_quat(q), rpy, atol=1e-9)


def test_dcm_matches_sandwich_product_and_convention():
    q = quat_from_euler(0.3, -0.2, 1.1)
    v = np.array([1.0, -2.0, 0.5])
    rotated = quat_multiply(quat_multiply(q, np.array([0.0, *v])), q * np.array([1, -1, -1, -1]))[1:]
    np.testing.assert_allclose(quat_to_dcm(q) @ v, rotated, atol=1e-12)
    # a 90° yaw turns body forward into east
    np.testing.assert_allclose(quat_to_dcm(quat_from_euler(0, 0, math.pi / 2)) @ [1, 0, 0], [0, 1, 0], atol=1e-12)


def test_left_and_right_matrices():
    rng = np.random.default_rng(3)
    q, p = rng.normal(size=4), rng.normal(size=4)
    np.testing.assert_allclose(quat_left_matrix(q) @ p, quat_multiply(q, p))
    np.testing.assert_allclose(quat_right_matrix(p) @ q, quat_multiply(q, p))


@given(angles)
def test_euler_jacobian_against_central_differences(rpy):
    q = quat_from_euler(*rpy)

    def f(qq):
        e = euler_from_quat(qq / np.linalg.norm(qq))
        e[0] = wrap_pi(e[0] - rpy[0]) + rpy[0]
        e[2] = wrap_pi(e[2] - rpy[2]) + rpy[2]
        return e

    # compare on the tangent space of unit quaternions (the Jacobian of the unnormalised form
    # differs along q itself, which carries no rotation)
    proj = np.eye(4) - np.outer(q, q)
    np.testing.assert_allclose(euler_jacobian(q) @ proj, numeric_jacobian(f, q) @ proj, atol=2e-6)


def test_delta_quat_is_exact_rotation():
    phi = np.array([0.0, 0.0, 0.5])
    np.testing.assert_allclose(delta_quat(phi), quat_from_euler(0, 0, 0.5), atol=1e-15)
    assert yaw_from_quat(quat_from_euler(0.1, 0.2, -2.0)) == np.float64(-2.0) or abs(
        yaw_from_quat(quat_from_euler(0.1, 0.2, -2.0)) + 2.0) < 1e-12
    assert wrap_pi(3 * math.pi) == -math.pi
