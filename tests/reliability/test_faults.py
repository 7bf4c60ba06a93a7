"""Faults in SITL (fast versions): no crash, the right STATUSTEXT, bounded error."""

import dataclasses
import math
import random

from pymavlink.dialects.v20 import common as mavlink2

from tests.reliability.faults import run_with_faults

CRITICAL, ACTIVE = mavlink2.MAV_STATE_CRITICAL, mavlink2.MAV_STATE_ACTIVE


def test_gps_port_unplugged_and_replugged_recovers_within_2_s(tmp_path):
    def unplug(sim):
        sim.gps_link.unplugged = True
        sim.world.gps.power_cycle()          # the receiver lost power too: 9600 bd again

    def replug(sim):
        sim.gps_link.unplugged = False
        sim.replugged_us = sim.clock.now_us()

    def keep_fixes(sim):
        sim.gps_fixes = []
        on_gps = sim.bridge.on_gps
        sim.bridge.on_gps = lambda fix: (sim.gps_fixes.append(fix), on_gps(fix))

    r = run_with_faults(tmp_path, "hover", 20.0, [(6.0, unplug), (10.0, replug)], wrap=keep_fixes)
    gps = r.sim.gps
    assert gps.state == "running" and gps.stats.reconnects >= 1
    assert "GPS lost" in r.texts and "GPS recovered" in r.texts and any("port lost" in t for t in r.texts)
    first_fix_after = min(f.rx_t_us for f in r.sim.gps_fixes if f.rx_t_us > r.sim.replugged_us)
    assert (first_fix_after - r.sim.replugged_us) / 1e6 <= 2.0
    assert r.table["horizontal position m"][1] < 6.0


def test_gps_silent_20_s_degrades_and_recovers(tmp_path):
    r = run_with_faults(tmp_path, "gps-outage", 60.0)
    assert "GPS lost" in r.texts and "GPS recovered" in r.texts
    statuses = [s for _, s in r.heartbeats]
    assert CRITICAL in statuses and statuses[-1] == ACTIVE
    quality = [o.quality for o in r.odometry]
    assert min(quality) < max(quality[:200]) and quality[-1] >= 50
    sigma = [math.sqrt(o.pose_covariance[0]) for o in r.odometry]
    assert max(sigma) > 3 * min(sigma[100:300])           # the covariance grew during the outage


def test_imu_disconnected_spi_reads_ffff(tmp_path):
    def pull(sim):
        sim.world.imu.disconnected = True

    def back(sim):
        sim.world.imu.disconnected = False

    r = run_with_faults(tmp_path, "hover", 14.0, [(5.0, pull), (6.0, back)])
    assert r.sim.imu.stats.bus_faults > 700
    assert "IMU: no response on SPI (all 0xFFFF/0x0000)" in r.texts and "IMU lost" in r.texts
    assert CRITICAL in [s for _, s in r.heartbeats] and r.heartbeats[-1][1] == ACTIVE
    assert r.table["velocity m/s"][1] < 1.0                # no free-fall integrated from 0xFFFF words


def test_i2c_errors_at_10_percent_of_cycles(tmp_path):
    def flaky(sim):
        sim.world.sonar.fail_probability = 0.10

    r = run_with_faults(tmp_path, "hover", 15.0, [(0.0, flaky)])
    assert r.sim.sonar.stats.i2c_errors > 10
    assert r.table["down position m"][0] < 0.2


def test_50_m_gps_jump_is_gated(tmp_path):
    """A 3 s, 50 m jump (multipath, a bad fix streak) is refused; one longer than EKF_GATE_TOUT would
    be accepted through a reset (tests/estimator/test_ekf.py)."""
    def jump(sim):
        sim.original_error = original = sim.world.gps_model.error

        def shifted():
            err, vel = original()
            err = err.copy()
            err[0] += 50.0
            return err, vel
        sim.world.gps_model.error = shifted

    def restore(sim):
        sim.world.gps_model.error = sim.original_error

    r = run_with_faults(tmp_path, "hover", 14.0, [(6.0, jump), (9.0, restore)])
    assert any("gps_pos rejected by gate" in t for t in r.texts)
    assert r.table["horizontal position m"][1] < 6.0             # the jump never pulled the estimate


def test_nan_in_any_sensor_field_never_reaches_the_filter(tmp_path):
    def poison(sim):
        nav = sim.navigator
        rng = random.Random(1)
        read = nav.imu.read

        def bad_read():
            s = read()
            if s is not None and rng.random() < 0.01:
                field = rng.choice(["gyro_rad_s", "accel_m_s2", "mag_gauss"])
                vec = list(getattr(s, field))
                vec[rng.randrange(3)] = math.nan
                s = dataclasses.replace(s, **{field: tuple(vec)})
            return s
        nav.imu.read = bad_read
        on_gps = sim.bridge.on_gps
        sim.bridge.on_gps = lambda fix: on_gps(dataclasses.replace(fix, lat_deg=math.nan)
                                               if rng.random() < 0.1 else fix)
        on_range = sim.bridge.on_range
        sim.bridge.on_range = lambda r: on_range(dataclasses.replace(r, range_m=math.nan)
                                                 if rng.random() < 0.1 else r)

    r = run_with_faults(tmp_path, "hover", 15.0, wrap=poison)
    ekf = r.sim.bridge.ekf
    import numpy as np
    assert np.isfinite(ekf.x).all() and np.isfinite(ekf.P).all() and ekf.reset_counter == 0
    assert ekf.rejected["imu"] > 50 and r.sim.bridge.pipeline.stats.rejected_inputs > 3
    assert r.table["horizontal position m"][0] < 3.0


def test_clock_jitter_of_2_ms_on_imu_timestamps(tmp_path):
    def jitter(sim):
        read = sim.navigator.imu.read
        rng = random.Random(2)

        def jittered():
            s = read()
            return None if s is None else dataclasses.replace(s, t_us=s.t_us + rng.randint(-2000, 2000))
        sim.navigator.imu.read = jittered

    r = run_with_faults(tmp_path, "hover", 15.0, wrap=jitter)
    assert r.sim.bridge.pipeline.stats.timing_anomalies > 1000
    assert r.table["velocity m/s"][0] < 0.5 and r.table["horizontal position m"][0] < 3.0
