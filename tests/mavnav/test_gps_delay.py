"""GPS latency compensation: fixes are fused against the filter's state at their valid time."""


import numpy as np
import pytest

from mavnav.drivers.samples import GpsFix, ImuSample
from mavnav.estimator.ekf import Ekf, EkfOptions
from mavnav.estimator.geodesy import GeoOrigin, ned_to_geodetic
from mavnav.pipeline import Pipeline, PipelineOptions
from mavnav.state_history import StateHistory

G = 9.80665
RATE_HZ = 819.2
LATENCY_US = 100_000
ORIGIN = GeoOrigin(-22.0064, -47.8972, 850.0)
REST_S, ACCEL_S, CRUISE_S, ACCEL_N = 2.0, 5.0, 5.0, 1.0   # rest, then 1 m/s² north for 5 s, then 5 m/s


def truth(t_s: float) -> tuple[float, float, float]:
    """North position, velocity and acceleration of the test flight."""
    if t_s < REST_S:
        return 0.0, 0.0, 0.0
    ta = min(t_s - REST_S, ACCEL_S)
    p, v = 0.5 * ACCEL_N * ta * ta, ACCEL_N * ta
    if t_s - REST_S > ACCEL_S:
        p += v * (t_s - REST_S - ACCEL_S)
        return p, v, 0.0
    return p, v, ACCEL_N


def fly(compensate: bool | str) -> tuple[list, np.ndarray]:
    """Noise-free flight: ``(t_s, status)`` of every GPS fusion, and ``[t_s, north error m, m/s]`` rows
    of the outputs. ``compensate``: False, True (the measurement-shift form) or "horizon"."""
    ekf = Ekf(EkfOptions(model="bias"))
    statuses = []
    options = PipelineOptions(origin=ORIGIN, gps_delay_compensation=bool(compensate),
                              delayed_horizon=compensate == "horizon", horizon_delay_s=LATENCY_US / 1e6)
    pipe = Pipeline(ekf, options,
                    on_status=lambda s: statuses.append((s.t_us / 1e6, s)) if s.sensor.startswith("gps") else None)
    period_us = 1e6 / RATE_HZ
    next_fix_us = 0
    errors = []
    for k in range(round((REST_S + ACCEL_S + CRUISE_S) * RATE_HZ)):
        t_us = round(k * period_us)
        if t_us >= next_fix_us:                       # 10 Hz fixes, each describing 100 ms ago
            valid_us = t_us - LATENCY_US
            p, v, _ = truth(max(0.0, valid_us / 1e6))
            lat, lon, h = ned_to_geodetic(ORIGIN, np.array([p, 0.0, 0.0]))
            pipe.on_gps(GpsFix(valid_us, t_us, "", lat, lon, h, 0.0, 1, 9, 0.9, v, 0.0))
            next_fix_us += 100_000
        _, _, a = truth(t_us / 1e6)
        pipe.on_imu(ImuSample(t_us, (0.0, 0.0, 0.0), (a, 0.0, -G), (0.2, 0.0, 0.4), 101325.0, 25.0, 5.0))
        if ekf.initialized and k % 82 == 41:
            p, v, _ = truth(t_us / 1e6)
            x = ekf.output_state()
            errors.append((t_us / 1e6, x[0] - p, x[3] - v))
    return statuses, np.array(errors)


def innovations(statuses, sensor: str, t0: float, t1: float) -> np.ndarray:
    return np.array([s.innovation[0] for t, s in statuses if s.sensor == sensor and t0 <= t < t1])


def between(errors: np.ndarray, t0: float, t1: float) -> np.ndarray:
    return errors[(errors[:, 0] >= t0) & (errors[:, 0] < t1)]


@pytest.fixture(scope="module")
def flights():
    return {compensate: fly(compensate) for compensate in (False, True, "horizon")}


CRUISE = (REST_S + ACCEL_S + 2.0, 99.0)
ACCELERATING = (REST_S + 2.0, REST_S + ACCEL_S)


def test_without_compensation_the_estimate_lags_behind_the_vehicle(flights):
    _, errors = flights[False]
    # the filter follows fixes that are 100 ms old: at 5 m/s it sits about 0.5 m behind, and while
    # accelerating at 1 m/s² its velocity is about 0.1 m/s low
    assert between(errors, *CRUISE)[:, 1].mean() < -0.3
    assert between(errors, *ACCELERATING)[:, 2].mean() < -0.05


@pytest.mark.parametrize("form", [True, "horizon"])
def test_with_compensation_the_estimate_is_where_the_vehicle_is(flights, form):
    statuses, errors = flights[form]
    assert abs(between(errors, *CRUISE)[:, 1]).max() < 0.05
    assert abs(between(errors, *ACCELERATING)[:, 2]).max() < 0.02
    for sensor in ("gps_pos", "gps_vel"):
        assert abs(innovations(statuses, sensor, *ACCELERATING).mean()) < 0.01
    assert all(s.fused for _, s in statuses)


def test_history_shift_is_prediction_only_and_nearest_in_time():
    h = StateHistory(span_us=1_000_000)
    assert h.shift_since(0) == [0.0] * 6                       # nothing kept yet
    for k in range(100):
        corrected = k > 50          # the fusion at sample 50 moved p by −1 and v by +0.5 for good
        h.after_predict(k * 1000, [k - 1.0 if corrected else float(k), 0, 0, 1.5 if corrected else 1.0, 0, 0])
        if k == 50:
            h.after_fusion([50.0, 0, 0, 1.0, 0, 0], [49.0, 0, 0, 1.5, 0, 0])
    # prediction moved p by 1 per sample from 40 to 99; the correction at 50 is not counted
    assert h.shift_since(40_000) == pytest.approx([59.0, 0, 0, 0, 0, 0])
    assert h.shift_since(40_400) == h.shift_since(40_000)     # nearest sample
    assert h.shift_since(40_600) == h.shift_since(41_000)
    assert h.shift_since(-5) == [0.0] * 6 and h.shift_since(200_000) == [0.0] * 6
    h.clear()
    assert h.shift_since(50_000) == [0.0] * 6


def test_history_keeps_only_its_span():
    h = StateHistory(span_us=10_000)
    for k in range(10_000):
        h.after_predict(k * 1000, [float(k)] * 6)
    assert len(h._t) <= 2 * 10 + 64
    assert h.shift_since(9_999_000 - 5_000)[0] == pytest.approx(5.0)
    assert h.shift_since(9_999_000) == [0.0] * 6
    assert h.shift_since(9_999_000 - 100_000) == [0.0] * 6     # far beyond the span: trimmed


@pytest.mark.parametrize("horizon", [False, True])
def test_a_position_reset_does_not_leak_into_the_shift_of_later_fixes(horizon):
    """GPS re-appears 50 m away for good: after the gate-timeout reset the fixes fuse normally (the
    reset jump is a correction, not motion: it must not enter the shift of a fix valid before it)."""
    ekf = Ekf(EkfOptions(model="bias"))
    statuses = []
    pipe = Pipeline(ekf, PipelineOptions(origin=ORIGIN, gps_delay_compensation=True, delayed_horizon=horizon),
                    on_status=lambda s: statuses.append((s.t_us / 1e6, s)) if s.sensor == "gps_pos" else None)
    period_us = 1e6 / RATE_HZ
    next_fix_us = 0
    for k in range(round(14.0 * RATE_HZ)):
        t_us = round(k * period_us)
        if t_us >= next_fix_us:
            north = 50.0 if t_us > 3_000_000 else 0.0
            lat, lon, h = ned_to_geodetic(ORIGIN, np.array([north, 0.0, 0.0]))
            pipe.on_gps(GpsFix(t_us - LATENCY_US, t_us, "", lat, lon, h, 0.0, 1, 9, 0.9, 0.0, 0.0))
            next_fix_us += 50_000   # 20 Hz: the fix after the reset was valid before it
        pipe.on_imu(ImuSample(t_us, (0.0, 0.0, 0.0), (0.0, 0.0, -G), (0.2, 0.0, 0.4), 101325.0, 25.0, 5.0))
    resets = [t for t, s in statuses if s.reason == "reset"]
    assert len(resets) == 1 and 7.5 <= resets[0] <= 8.5          # 5 s of rejected fixes (valid times)
    after = [s for t, s in statuses if t > resets[0]]
    assert after and all(s.fused and abs(s.innovation[0]) < 1.0 for s in after)
    assert ekf.reset_counter == 1 and abs(ekf.x[0] - 50.0) < 1.0
    # and the outputs jumped with the filter (delayed horizon: the output predictor's present)
    assert abs(ekf.position_ned[0] - 50.0) < 1.0
