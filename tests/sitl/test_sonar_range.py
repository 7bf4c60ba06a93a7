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


# 0.25 m → 4 m (sonar) → 10 m (above its 7.65 m) → back to 2 m; the barometer jumps 2 m up there
ABOVE = [(3.0, [0, 0, -0.25]), (4.0, [0, 0, -4.0]), (2.0, [0, 0, -4.0]), (4.0, [0, 0, -10.0]),
         (7.0, [0, 0, -10.0]), (5.0, [0, 0, -2.0]), (4.0, [0, 0, -2.0])]


def baro_drifts_2_m(sim):
    sim.world.imu_model._baro_drift -= 22.0       # Pa: the barometer now reads ≈ 2 m high


def test_above_range_the_baro_takes_over_and_back_in_range_the_sonar_wins(tmp_path):
    run = run_with_faults(tmp_path, "hover", 29.0, actions=[(17.0, baro_drifts_2_m)], wrap=flight(ABOVE))
    sent = run.sim.autopilot.of("DISTANCE_SENSOR")
    ceiling = [m for m in sent if m.current_distance >= MAX_CM]
    assert len(ceiling) > 60                               # ≥ 7 s at 10 m: no echo, reported as such
    assert all(m.signal_quality == 1 and m.current_distance > m.max_distance for m in ceiling)
    assert not [m for m in sent if m.signal_quality != 1 and not m.min_distance <= m.current_distance < MAX_CM]
    p = run.sim.bridge.pipeline
    assert p.stats.statuses["baro"].fused                  # the barometer held the height up there
    assert down_errors(run.sim, 13.0, 17.0).max() < 0.6
    assert down_errors(run.sim, 19.5, 20.0).min() > 0.5    # ... and followed its 2 m drift
    assert down_errors(run.sim, 26.0, 29.0).max() < 0.05   # back on the sonar: the ground is where it says
    assert any(t.startswith("EKF reset") and "height reset to sonar" in t for t in run.texts)
    assert p.stats.statuses["sonar"].fused


# hover at 3 m; the sonar sticks at 3.00 m while the vehicle climbs to 6 m, then it comes unstuck
STUCK = [(3.0, [0, 0, -0.25]), (3.0, [0, 0, -3.0]), (4.0, [0, 0, -3.0]), (4.0, [0, 0, -6.0]),
         (5.0, [0, 0, -6.0]), (4.0, [0, 0, -2.0]), (4.0, [0, 0, -2.0])]


def stick(sim):
    sim.world.sonar.force_raw_cm = 300


def unstick(sim):
    sim.world.sonar.force_raw_cm = None


def test_stuck_sonar_is_reported_excluded_and_readmitted_when_it_moves(tmp_path):
    run = run_with_faults(tmp_path, "hover", 27.0, actions=[(8.0, stick), (19.0, unstick)], wrap=flight(STUCK))
    assert "SONAR stuck at 3.00 m: excluded" in run.texts
    assert "SONAR moving again: re-admitted" in run.texts
    p = run.sim.bridge.pipeline
    assert p.stats.sonar_stuck > 50
    stuck_sent = [m for m in run.sim.autopilot.of("DISTANCE_SENSOR") if m.signal_quality == 1]
    assert len(stuck_sent) > 50                             # the autopilot is told it is invalid too
    assert down_errors(run.sim, 15.0, 19.0).max() < 0.6     # the baro, not the stuck 3 m
    assert down_errors(run.sim, 24.0, 27.0).max() < 0.05

