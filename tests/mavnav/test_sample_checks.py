"""Impossible sensor values are refused before the filter, and the filter refuses them again."""

import dataclasses
import math

from mavnav.drivers.samples import RangeSample
from mavnav.sample_checks import gps_problem
from tests.mavnav.bridge.harness import drive, fix_at, gcs_bridge, rest_imu


def test_negative_pressure_nan_and_absurd_values_never_reach_the_filter(tmp_path):
    with gcs_bridge(tmp_path) as (gcs, link, clock, bridge):
        drive(bridge, clock, 2.0)
        assert bridge.ekf.initialized
        before = bridge.pipeline.stats.rejected_inputs
        x0 = bridge.ekf.x.copy()
        t = clock.now_us() + 600_000                      # sonar stale: the barometer is fused
        # model bias fuses the barometer and magnetometer at its filter rate (819.2/4 Hz): a value is
        # looked at when the filter would use it, so each bad one lasts 4 samples (one filter step)
        held = [p for p in (-5.0, 0.0, 1e9) for _ in range(4)]
        bad = [dataclasses.replace(rest_imu(t + 1220 * k), pressure_pa=p) for k, p in enumerate(held)]
        bad += [dataclasses.replace(rest_imu(t + 20_000 + 1220 * k), gyro_rad_s=g)
                for k, g in enumerate(((1e9, 0.0, 0.0), (math.nan, 0.0, 0.0)))]
        held = [m for m in (math.inf, 1e6) for _ in range(4)]
        bad += [dataclasses.replace(rest_imu(t + 25_000 + 1220 * k), mag_gauss=(m, 0.0, 0.0))
                for k, m in enumerate(held)]
        for k, sample in enumerate(bad):
            bridge.pipeline.options.baro_rate_hz = bridge.pipeline.options.mag_rate_hz = 1e6   # fuse every sample
            clock.set_us(sample.t_us)
            bridge.on_imu(sample)                          # a negative pressure raised TypeError in fuse_baro
            assert math.isfinite(float(bridge.ekf.x.sum())), k
        for fix in (dataclasses.replace(fix_at(t + 40_000), lat_deg=95.0),
                    dataclasses.replace(fix_at(t + 40_000), alt_msl_m=1e7),
                    dataclasses.replace(fix_at(t + 40_000), speed_m_s=math.nan)):
            assert gps_problem(fix)
            bridge.on_gps(fix)
        bridge.on_range(RangeSample(t + 40_000, math.inf, True, 0))
        assert bridge.pipeline.stats.rejected_inputs - before >= 2 + 2 + 2 + 3   # pressure, gyro, mag, GPS
        assert abs(bridge.ekf.x[0:3] - x0[0:3]).max() < 0.1
        drive(bridge, clock, 1.0)                          # and it flies on
        assert bridge.ekf.initialized and math.isfinite(float(bridge.ekf.P.sum()))


def test_fuse_functions_refuse_non_real_values_themselves(tmp_path):
    with gcs_bridge(tmp_path) as (gcs, link, clock, bridge):
        drive(bridge, clock, 2.0)
        ekf, t = bridge.ekf, clock.now_us()
        for status in (ekf.fuse_baro(complex(-1.0, 2.0), t), ekf.fuse_baro(math.nan, t), ekf.fuse_sonar(math.inf, t),
                       ekf.fuse_yaw(None, t), ekf.fuse_gps_position([math.nan, 0.0, 0.0], t),
                       ekf.fuse_gps_velocity([0.0, math.inf], t)):
            assert not status.fused and status.reason == "non-finite"
