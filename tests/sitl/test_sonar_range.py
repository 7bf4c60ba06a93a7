"""The sonar out of its range and stuck, in SITL: what the filter does and what the autopilot is told."""

import numpy as np

from mavnav.sitl.trajectory import Waypoints
from tests.reliability.faults import run_with_faults

MAX_CM = 765


def flight(legs):
    """Replace the scenario's trajectory (the runner picks it by name) before the run starts."""
    def wrap(sim):
        sim.world.trajectory = Waypoints([0, 0, -0.25], legs)
    return wrap


def down_errors(sim, t0_s, t1_s):
    t = np.array(sim.errors.t_s)
    keep = (t >= t0_s) & (t < t1_s)
    return np.abs(sim.errors.pos_ned[keep, 2])


# 0.25 m → 4 m (sonar) → 12 m (above its 7.65 m) → back to 2 m
ABOVE = [(5.0, [0, 0, -0.25]), (5.0, [0, 0, -4.0]), (4.0, [0, 0, -4.0]), (6.0, [0, 0, -12.0]),
         (10.0, [0, 0, -12.0]), (7.0, [0, 0, -2.0]), (6.0, [0, 0, -2.0])]


def test_above_range_the_baro_takes_over_and_back_in_range_the_sonar_wins(tmp_path):
    run = run_with_faults(tmp_path, "hover", 43.0, wrap=flight(ABOVE))
    sent = run.sim.autopilot.of("DISTANCE_SENSOR")
    ceiling = [m for m in sent if m.current_distance >= MAX_CM]
    assert len(ceiling) > 80                               # ≥ 10 s at 12 m: no echo, reported as such
    assert all(m.signal_quality == 1 and m.current_distance > m.max_distance for m in ceiling)
    assert not [m for m in sent if m.signal_quality != 1 and not m.min_distance <= m.current_distance < MAX_CM]
    p = run.sim.bridge.pipeline
    assert p.stats.statuses["baro"].fused                  # the barometer held the height up there
    assert down_errors(run.sim, 20.0, 30.0).max() < 0.6
    assert down_errors(run.sim, 38.0, 43.0).max() < 0.05   # back on the sonar, to its few cm
    assert p.stats.statuses["sonar"].fused


# hover at 3 m; the sonar sticks at 3.00 m while the vehicle climbs to 6 m, then it comes unstuck
STUCK = [(5.0, [0, 0, -0.25]), (4.0, [0, 0, -3.0]), (6.0, [0, 0, -3.0]), (5.0, [0, 0, -6.0]),
         (8.0, [0, 0, -6.0]), (5.0, [0, 0, -2.0]), (5.0, [0, 0, -2.0])]


def stick(sim):
    sim.world.sonar.force_raw_cm = 300


def unstick(sim):
    sim.world.sonar.force_raw_cm = None


def test_stuck_sonar_is_reported_excluded_and_readmitted_when_it_moves(tmp_path):
    run = run_with_faults(tmp_path, "hover", 38.0, actions=[(13.0, stick), (27.0, unstick)], wrap=flight(STUCK))
    assert "SONAR stuck at 3.00 m: excluded" in run.texts
    assert "SONAR moving again: re-admitted" in run.texts
    p = run.sim.bridge.pipeline
    assert p.stats.sonar_stuck > 50
    stuck_sent = [m for m in run.sim.autopilot.of("DISTANCE_SENSOR") if m.signal_quality == 1]
    assert len(stuck_sent) > 50                             # the autopilot is told it is invalid too
    assert down_errors(run.sim, 22.0, 27.0).max() < 0.6     # the baro, not the stuck 3 m
    assert down_errors(run.sim, 34.0, 38.0).max() < 0.05


def baro_drifts_2_m(sim):
    sim.world.imu_model._baro_drift -= 22.0       # Pa: the barometer now reads ≈ 2 m high


def test_back_in_range_a_drifted_height_is_reset_to_the_sonar_not_refused(tmp_path):
    run = run_with_faults(tmp_path, "hover", 43.0, actions=[(22.0, baro_drifts_2_m)], wrap=flight(ABOVE))
    assert down_errors(run.sim, 28.0, 30.0).min() > 1.0        # up there the estimate follows the baro
    assert down_errors(run.sim, 38.0, 43.0).max() < 0.05        # the ground is where the sonar says
    assert any(t.startswith("EKF reset") and "height reset to sonar" in t for t in run.texts)
    assert run.sim.bridge.pipeline.stats.statuses["sonar"].fused
