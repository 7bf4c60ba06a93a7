"""Faults in SITL (fast versions): no crash, the right STATUSTEXT, bounded error."""

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from tests.reliability.faults import (
    clock_jitter,
    flaky_i2c,
    gps_jump,
    gps_jump_end,
    gps_recovery_s,
    imu_skips,
    keep_fixes,
    poison_nan,
    pull_imu,
    reconnect_imu,
    replug_gps,
    run_with_faults,
    unplug_gps,
)

CRITICAL, ACTIVE = mavlink2.MAV_STATE_CRITICAL, mavlink2.MAV_STATE_ACTIVE


def test_gps_port_unplugged_and_replugged_recovers_within_2_s(tmp_path):
    r = run_with_faults(tmp_path, "hover", 20.0, [(6.0, unplug_gps), (10.0, replug_gps)], wrap=keep_fixes)
    assert r.sim.gps.state == "running" and r.sim.gps.stats.reconnects >= 1
    assert "GPS lost" in r.texts and "GPS recovered" in r.texts and any("port lost" in t for t in r.texts)
    assert gps_recovery_s(r.sim) <= 2.0
    assert r.table["horizontal position m"][1] < 6.0


def test_gps_silent_20_s_degrades_and_recovers(tmp_path):
    r = run_with_faults(tmp_path, "gps-outage", 60.0)
    assert "GPS lost" in r.texts and "GPS recovered" in r.texts
    statuses = [s for _, s in r.heartbeats]
    assert CRITICAL in statuses and statuses[-1] == ACTIVE
    quality = [o.quality for o in r.odometry]
    assert min(quality) < max(quality[:200]) and quality[-1] >= 50
    sigma = [o.pose_covariance[0] ** 0.5 for o in r.odometry]
    assert max(sigma) > 3 * min(sigma[100:300])           # the covariance grew during the outage


def test_imu_repeated_and_lost_samples(tmp_path):
    r = run_with_faults(tmp_path, "hover", 10.0, wrap=imu_skips)
    stats = r.sim.imu.stats
    assert stats.repeated > 50 and stats.lost > 50
    assert r.table["velocity m/s"][0] < 0.3


def test_imu_disconnected_spi_reads_ffff(tmp_path):
    r = run_with_faults(tmp_path, "hover", 14.0, [(5.0, pull_imu), (6.0, reconnect_imu)])
    assert r.sim.imu.stats.bus_faults > 700
    assert "IMU: no response on SPI (all 0xFFFF/0x0000)" in r.texts and "IMU lost" in r.texts
    assert CRITICAL in [s for _, s in r.heartbeats] and r.heartbeats[-1][1] == ACTIVE
    assert r.table["velocity m/s"][1] < 1.0                # no free-fall integrated from 0xFFFF words


def test_i2c_errors_at_10_percent_of_cycles(tmp_path):
    r = run_with_faults(tmp_path, "hover", 15.0, [(0.0, flaky_i2c)])
    assert r.sim.sonar.stats.i2c_errors > 10
    assert r.table["down position m"][0] < 0.2


def test_50_m_gps_jump_is_gated(tmp_path):
    """A 3 s, 50 m jump (multipath, a bad fix streak) is refused; one longer than EKF_GATE_TOUT would
    be accepted through a reset (tests/estimator/test_ekf.py)."""
    r = run_with_faults(tmp_path, "hover", 14.0, [(6.0, gps_jump), (9.0, gps_jump_end)])
    assert any("gps_pos rejected by gate" in t for t in r.texts)
    assert r.table["horizontal position m"][1] < 6.0             # the jump never pulled the estimate


def test_nan_in_any_sensor_field_never_reaches_the_filter(tmp_path):
    r = run_with_faults(tmp_path, "hover", 15.0, wrap=poison_nan)
    ekf = r.sim.bridge.ekf
    assert np.isfinite(ekf.x).all() and np.isfinite(ekf.P).all() and ekf.reset_counter == 0
    # refused before the filter (mavnav.sample_checks), so predict never even sees them
    assert ekf.rejected["imu"] == 0 and r.sim.bridge.pipeline.stats.rejected_inputs > 50
    assert r.table["horizontal position m"][0] < 3.0


def test_clock_jitter_of_2_ms_on_imu_timestamps(tmp_path):
    r = run_with_faults(tmp_path, "hover", 15.0, wrap=clock_jitter)
    assert r.sim.bridge.pipeline.stats.timing_anomalies > 1000
    assert r.table["velocity m/s"][0] < 0.5 and r.table["horizontal position m"][0] < 3.0
