"""The vibration meter (estimator/vibration.py) and its hook into Q (EKF_VIBE_ACC / EKF_VIBE_GYR):
white noise reads its own variance at a log's 25 Hz and at the ADIS16407's 819.2 Hz, slow
motion reads as none, the added variance is (k σ)²/n, and the pipeline's covariance grows with
the measured vibration only when the scale is on."""

import math

import numpy as np
import pytest

from mavnav.drivers.samples import GpsFix, ImuSample
from mavnav.estimator.ekf import Ekf, EkfOptions
from mavnav.estimator.geodesy import GeoOrigin
from mavnav.estimator.params import FilterParams, spec_by_name, with_changes
from mavnav.estimator.vibration import VibrationMeter, lowpass_gain
from mavnav.pipeline import Pipeline, PipelineOptions

G = 9.80665


def mean_reading(rate_hz, accel_fn, seconds=40.0):
    """The accel reading (m/s²)², x axis, averaged over the second half of the run."""
    meter, dt = VibrationMeter(), 1.0 / rate_hz
    n = round(seconds * rate_hz)
    readings = []
    for k in range(n):
        meter.add((0.0, 0.0, 0.0), (accel_fn(k, k * dt), 0.0, -G), dt)
        if k >= n // 2:
            readings.append(meter.accel_var_m2_s4[0])
    return float(np.mean(readings))


@pytest.mark.parametrize("rate_hz", [25.0, 819.2])
def test_white_noise_reads_its_variance_at_any_rate(rate_hz):
    seconds = 400.0 if rate_hz < 100 else 40.0      # ≥ 10 000 samples: the mean to a few %
    noise = np.random.default_rng(7).normal(0.0, 0.8, round(seconds * rate_hz))
    reading = mean_reading(rate_hz, lambda k, t: noise[k], seconds)
    # 0.64 within 5 %: at 25 Hz the floor's step gain is 0.56; read after its update (ArduPilot's
    # form at kHz rates) the same noise would give about 0.64 · (1 − 0.56)² ≈ 0.12
    assert lowpass_gain(5.0, 1 / 25.0) == pytest.approx(0.557, abs=1e-3)
    assert reading == pytest.approx(0.64, rel=0.05)


def test_slow_motion_is_not_vibration_and_fast_motion_is():
    slow = mean_reading(819.2, lambda k, t: 2.0 * math.sin(2 * math.pi * 0.5 * t), seconds=10)
    fast = mean_reading(819.2, lambda k, t: 2.0 * math.sin(2 * math.pi * 40.0 * t), seconds=10)
    # power A²/2 = 2 (m/s²)² seen through the floor's first-order high-pass, |H|² = r²/(1 + r²) with
    # r = f / 5 Hz: a 0.5 Hz manoeuvre reads 1 % of its power, a 40 Hz vibration nearly all of it
    assert slow == pytest.approx(2.0 * 0.01 / 1.01, rel=0.1)
    assert fast == pytest.approx(2.0 * 64 / 65, rel=0.05)


def test_extra_variance_is_scale_squared_times_reading_over_samples():
    meter = VibrationMeter()
    meter.add((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.01)
    meter.add((0.1, 0.0, 0.2), (1.0, -2.0, 0.5), 0.01)
    gyro_var, accel_var = meter.gyro_var_rad2_s2, meter.accel_var_m2_s4
    assert min(gyro_var[0], gyro_var[2], *accel_var) > 0.0
    g, f = meter.extra_variance(2.0, 0.5, 4, (1.0, 1.0, 1.0), None)
    assert f == pytest.approx([4.0 / 4 * v for v in accel_var])
    assert g == pytest.approx([1.0 + 0.25 / 4 * v for v in gyro_var])
    # a scale of 0 adds nothing, and leaves "nothing to add" as None (the filter's cached Q path)
    assert meter.extra_variance(0.0, 0.0, 4, None, None) == (None, None)
    base = (0.1, 0.2, 0.3)
    assert meter.extra_variance(0.0, 0.0, 1, base, base) == (base, base)


def test_scales_are_declared_parameters_off_by_default():
    for name, field in (("EKF_VIBE_ACC", "accel_vibe_scale"), ("EKF_VIBE_GYR", "gyro_vibe_scale")):
        spec = spec_by_name(name)
        assert spec.field == field and spec.min == 0.0 and spec.default == 0.0 and spec.max >= 5.0
    assert with_changes(FilterParams(), {"EKF_VIBE_ACC": 1.5}).accel_vibe_scale == 1.5


def velocity_variance_after(scale, accel_noise_m_s2, model="bias"):
    """North velocity variance (m/s)² after 20 s hovering on GPS (5 Hz fixes, 1.5 m / 0.6 m/s
    reported) with a 25 Hz IMU whose accelerometer shakes by ``accel_noise_m_s2``: P's steady
    state, which grows with Q's input variance."""
    ekf = Ekf(EkfOptions(model=model))
    ekf.set_params({"EKF_VIBE_ACC": scale})
    pipe = Pipeline(ekf, PipelineOptions(origin=GeoOrigin(52.8, -4.12, 20.0), imu_period_s=0.04))
    rng = np.random.default_rng(3)
    for k in range(500):
        t = k * 40_000
        if k % 5 == 0:
            pipe.on_gps(GpsFix(t, t, "", 52.8, -4.12, 20.0, 0.0, 1, 12, 0.6, 0.0, 0.0, 1.5, 2.0, 0.6))
        noise = rng.normal(0.0, accel_noise_m_s2, 3)
        pipe.on_imu(ImuSample(t, (0.0, 0.0, 0.0), (noise[0], noise[1], -G + noise[2]), (0.2, 0.0, 0.4),
                              101325.0, 25.0, 5.0))
    assert ekf.initialized
    return float(ekf.P[3, 3])


def test_the_pipeline_widens_q_by_the_measured_vibration_only_when_on():
    quiet_off, quiet_on = velocity_variance_after(0.0, 0.0), velocity_variance_after(1.0, 0.0)
    assert quiet_on == quiet_off                 # nothing measured, nothing added: bit-identical
    shaking_off, shaking_on = velocity_variance_after(0.0, 1.0), velocity_variance_after(1.0, 1.0)
    assert shaking_on > 1.3 * shaking_off
    # model thesis has no front end and keeps the thesis's fixed Q
    assert velocity_variance_after(1.0, 1.0, "thesis") == velocity_variance_after(0.0, 1.0, "thesis")


def test_the_published_presets_load_as_their_sources_say():
    """ekf2/EKF3 defaults are per-step σ at 10 / 12 ms: a density σ·√dt, so at the step's own rate the
    loader gives back the published σ (0.35 m/s², 0.015 rad/s)."""
    from mavnav.config import load_preset
    from mavnav.paths import packaged_config_dir

    for name, step_s in (("ekf2-defaults", 0.010), ("ekf3-defaults", 0.012)):
        p = load_preset(packaged_config_dir() / "noise" / f"{name}.toml", 1.0 / step_s)
        assert p.accel_sigma_m_s2 == pytest.approx((0.35,) * 3, rel=1e-3)
        assert p.gyro_sigma_rad_s == pytest.approx((0.015,) * 3, rel=1e-3)
        assert p.gyro_bias_rw == pytest.approx(1e-3 * math.sqrt(step_s), rel=1e-3)
        assert p.accel_bias_rw == pytest.approx(3e-3 * math.sqrt(step_s), rel=1e-3)
        assert p.accel_vibe_scale == 0.0          # published: no vibration term
