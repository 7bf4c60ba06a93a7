"""Yaw from GPS velocity and the accelerometer (estimator/yaw_from_gps.py)."""

import math

import numpy as np

from mavnav.estimator.yaw_from_gps import AccelPairWindow, fit_yaw_error


def rotate(v_ne: np.ndarray, psi: float) -> np.ndarray:
    c, s = math.cos(psi), math.sin(psi)
    return np.column_stack((c * v_ne[:, 0] - s * v_ne[:, 1], s * v_ne[:, 0] + c * v_ne[:, 1]))


def test_the_fit_finds_the_rotation_and_its_sigma_is_honest():
    rng = np.random.default_rng(3)
    sigma_a, errors = 0.3, []
    for _ in range(400):
        true = rng.uniform(-math.pi, math.pi)
        est = rng.normal(0.0, 1.5, (20, 2))
        gps = rotate(est, true) + rng.normal(0.0, sigma_a, (20, 2))
        fit = fit_yaw_error(gps, est, sigma_a)
        errors.append(math.remainder(fit.yaw_error_rad - true, math.tau) / fit.sigma_rad)
    # normalised errors: mean 0, variance 1 (400 trials: ±0.15 is > 2σ of the sample variance)
    assert abs(np.mean(errors)) < 0.15
    assert abs(np.var(errors) - 1.0) < 0.2


def test_no_acceleration_gives_no_yaw():
    assert fit_yaw_error(np.zeros((5, 2)), np.zeros((5, 2)), 0.1) is None
    assert fit_yaw_error(np.zeros((0, 2)), np.zeros((0, 2)), 0.1) is None


def test_a_window_of_a_manoeuvre_recovers_a_40_degree_heading_error():
    """A vehicle weaving north-east; the filter's heading is 40° off, so its NED specific force is turned."""
    yaw_error = math.radians(40.0)
    imu_hz, gps_hz, window = 200.0, 5.0, AccelPairWindow(window_s=10.0, min_interval_s=0.2)
    rng = np.random.default_rng(1)

    def accel_true(t: float) -> np.ndarray:      # m/s², NED horizontal
        return np.array([2.0 * math.sin(0.9 * t), 1.5 * math.cos(0.6 * t)])

    def vel_true(t: float) -> np.ndarray:        # its integral, from v(0) = (0, 0)
        return np.array([2.0 * (1 - math.cos(0.9 * t)) / 0.9, 1.5 * math.sin(0.6 * t) / 0.6])

    steps_per_fix = round(imu_hz / gps_hz)
    fit = None
    for k in range(round(12 * gps_hz) + 1):
        t_fix = k / gps_hz
        if k:
            for i in range(steps_per_fix):       # the samples between the previous fix and this one
                t = t_fix - 1 / gps_hz + (i + 0.5) / imu_hz
                wrong = rotate(accel_true(t)[None, :], -yaw_error)[0]
                window.add_specific_force(t, np.array([*wrong, -9.8]) + rng.normal(0.0, 0.2, 3))
        window.add_gps_velocity(t_fix, vel_true(t_fix) + rng.normal(0.0, 0.05, 2))
        fit = window.fit(0.05)
    assert fit is not None
    assert fit.intervals == 50                   # 10 s at 5 Hz: the older ones left the window
    assert abs(math.degrees(fit.yaw_error_rad) - 40.0) < 3 * math.degrees(fit.sigma_rad) + 0.5
    assert math.degrees(fit.sigma_rad) < 2.0
    assert fit.usable(math.radians(5.0))
    assert fit.residual_rms_m_s2 < 1.0             # 2-D GPS noise alone: 0.05·√2·5·√2 = 0.5 m/s²


def test_an_outage_interval_is_dropped_not_averaged_over():
    window = AccelPairWindow(min_interval_s=0.1)
    window.add_gps_velocity(0.0, np.zeros(2))
    window.add_specific_force(2.5, np.array([1.0, 0.0, -9.8]))
    window.add_gps_velocity(5.0, np.array([5.0, 0.0]))        # 5 s without a fix: dropped
    window.add_specific_force(5.1, np.array([1.0, 0.0, -9.8]))
    window.add_gps_velocity(5.2, np.array([5.2, 0.0]))
    window.add_specific_force(5.3, np.array([1.0, 0.0, -9.8]))
    window.add_gps_velocity(5.4, np.array([5.4, 0.0]))
    fit = window.fit(0.05)
    assert fit.intervals == 2
    assert abs(fit.yaw_error_rad) < 1e-9


def test_vibration_alone_is_not_a_yaw():
    """On the ground both sides are noise: Σ|a_est|² > 0, but the fit is not coherent."""
    rng = np.random.default_rng(5)
    fit = fit_yaw_error(rng.normal(0.0, 0.6, (50, 2)), rng.normal(0.0, 0.5, (50, 2)), 0.1)
    assert fit.coherence < 0.5
    assert not fit.usable(math.radians(5.0))
    # the residual, not the σ handed in, sets the yaw noise
    assert fit.sigma_rad > 0.6 / math.sqrt(fit.excitation_m2_s4)
