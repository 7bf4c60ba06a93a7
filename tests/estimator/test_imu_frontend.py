"""IMU front end: coning and sculling against an exactly integrated motion, filter-rate output,
the low-rate path's discretisation variance, the once-only rate warning, and Q for averaged input."""

import math

import numpy as np
import pytest

from mavnav.estimator.ekf import Ekf, EkfOptions, InitialSigmas
from mavnav.estimator.imu_frontend import ImuFrontEnd
from mavnav.estimator.quaternion import delta_quat, quat_multiply, quat_to_dcm
from tests.estimator.helpers import REST_ACCEL

FS = 819.2
SUB = 64          # sub-steps per sensor sample for the "true" integrals


def rotvec(q):
    q = q if q[0] >= 0 else -q
    s = np.linalg.norm(q[1:])
    return np.zeros(3) if s < 1e-15 else q[1:] * 2 * math.atan2(s, q[0]) / s


def coning_body_rate(t, eps=0.05, omega=2 * math.pi * 20):
    """Classic coning: the body's x and y rates in quadrature (rad/s)."""
    return np.array([eps * omega * math.cos(omega * t), eps * omega * math.sin(omega * t), 0.0])


def sensor_stream(rate_fn, force_fn, n, dt):
    """Per-sample mean rate/force as an integrating sensor reports them, the true attitude and the
    true delta velocity in the frame at t = 0 (all by fine sub-stepping)."""
    q, dv_start = np.array([1.0, 0, 0, 0]), np.zeros(3)
    out = []
    for k in range(n):
        dth, dv = np.zeros(3), np.zeros(3)
        for j in range(SUB):
            t = (k + (j + 0.5) / SUB) * dt
            w, f = rate_fn(t), force_fn(t)
            dth += w * dt / SUB
            dv += f * dt / SUB
            dv_start += quat_to_dcm(q) @ f * dt / SUB
            q = quat_multiply(q, delta_quat(w * dt / SUB))
        out.append((dth / dt, dv / dt))
    return out, q, dv_start


def run_frontend(samples, dt):
    fe = ImuFrontEnd(FS / len(samples))
    outs = [fe.add(k, g, f, dt) for k, (g, f) in enumerate(samples)]
    assert outs[:-1] == [None] * (len(samples) - 1) and outs[-1] is not None
    return outs[-1]


def test_coning_correction_recovers_the_rotation_that_summing_misses():
    dt = 1 / FS
    samples, q_true, _ = sensor_stream(coning_body_rate, lambda t: np.zeros(3), 4, dt)
    d = run_frontend(samples, dt)
    truth = rotvec(q_true)
    summed = sum(g for g, _ in samples) * dt
    with_coning = np.array(d.gyro_rad_s) * d.dt_s
    assert d.samples == 4 and d.dt_s == pytest.approx(4 * dt)
    err_sum, err_fe = np.linalg.norm(summed - truth), np.linalg.norm(with_coning - truth)
    assert err_sum > 1e-6 and err_fe < 0.1 * err_sum          # the z (coning) term summing leaves out


def test_sculling_and_rotation_put_the_delta_velocity_in_the_start_frame():
    dt = 1 / FS
    w = np.array([0.0, 0.0, 3.0])                              # a 3 rad/s yaw with a force fixed in space

    def force_body(t):
        c, s = math.cos(3.0 * t), math.sin(3.0 * t)
        return np.array([c * 5.0, -s * 5.0, -9.8])            # (5, 0, −9.8) in the start frame

    samples, _, dv_true = sensor_stream(lambda t: w, force_body, 4, dt)
    d = run_frontend(samples, dt)
    summed = sum(f for _, f in samples) * dt
    dv = np.array(d.accel_m_s2) * d.dt_s
    assert np.linalg.norm(summed - dv_true) > 1e-5
    assert np.linalg.norm(dv - dv_true) < 0.05 * np.linalg.norm(summed - dv_true)


def test_low_rate_stream_goes_through_one_sample_at_a_time_with_its_discretisation_variance():
    fe = ImuFrontEnd(204.8)
    first = fe.add(0, (0.1, 0.0, 0.0), (0.0, 0.0, -9.8), 0.04)
    second = fe.add(40_000, (0.3, 0.0, -0.2), (1.0, 0.0, -9.8), 0.04)
    assert first.samples == second.samples == 1 and first.extra_gyro_var is None   # nothing to compare with
    assert second.dt_s == 0.04 and second.gyro_rad_s == (0.3, 0.0, -0.2)
    assert second.extra_gyro_var == pytest.approx((0.01, 0.0, 0.01))                 # (½ Δω)²
    assert second.extra_accel_var == pytest.approx((0.25, 0.0, 0.0))
    fast = ImuFrontEnd(204.8)
    assert fast.add(0, (1.0, 0, 0), (0, 0, -9.8), 1 / FS) is None                      # accumulating


def test_rate_warning_is_given_once_and_only_for_fast_motion():
    slow, fast = ImuFrontEnd(), ImuFrontEnd()
    for k in range(400):
        slow.add(k, (0.2, 0.0, 0.0), (0, 0, -9.8), 0.04)        # 25 Hz, 0.008 rad per sample
        fast.add(k, (2.0 * (-1) ** k, 0.0, 0.0), (0, 0, -9.8), 0.116)
    assert slow.warning is None
    assert "8.6 Hz" in fast.warning and "too slow for the motion" in fast.warning
    first = fast.warning
    fast.add(401, (0.0, 0.0, 0.0), (0, 0, -9.8), 0.116)
    assert fast.warning is first


def test_averaged_input_keeps_the_noise_per_second():
    """One predict of the mean of 4 samples over 4 dt grows P like 4 predicts of one sample each."""
    dt = 1 / FS
    a, b = Ekf(EkfOptions(model="bias")), Ekf(EkfOptions(model="bias"))
    for ekf in (a, b):
        ekf.initialize(np.zeros(3), np.zeros(3), np.array([1.0, 0, 0, 0]), InitialSigmas())
    p0 = a.P.copy()
    for _ in range(4):
        a.predict((0.0, 0.0, 0.0), REST_ACCEL, dt)
    b.predict((0.0, 0.0, 0.0), REST_ACCEL, 4 * dt, 0, samples=4)
    growth_a, growth_b = np.diagonal(a.P - p0)[3:9], np.diagonal(b.P - p0)[3:9]     # δv, δθ
    np.testing.assert_allclose(growth_b, growth_a, rtol=0.02)


def test_extra_variance_widens_the_predict():
    a, b = Ekf(EkfOptions(model="bias")), Ekf(EkfOptions(model="bias"))
    for ekf in (a, b):
        ekf.initialize(np.zeros(3), np.zeros(3), np.array([1.0, 0, 0, 0]), InitialSigmas())
    a.predict((0.0, 0.0, 0.0), REST_ACCEL, 0.04)
    b.predict((0.0, 0.0, 0.0), REST_ACCEL, 0.04, 0, 1, (0.01, 0.01, 0.01), (0.25, 0.25, 0.25))
    assert np.all(np.diagonal(b.P)[3:6] > np.diagonal(a.P)[3:6] + 0.25 * 0.04 ** 2 * 0.9)
