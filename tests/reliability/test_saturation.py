"""IMU saturation in SITL: a shake beyond the ADIS16407's range for 1 s and for 10 s is flagged,
reported once, and the estimate is back within 2× its pre-fault error 20 s after it ends."""

import numpy as np
import pytest

from tests.reliability.faults import imu_shock, run_with_faults

START_S = 15.0


def window_rms(errors, a_s: float, b_s: float) -> dict[str, float]:
    t = np.array(errors.t_s)
    m = errors._matrix()[(t >= a_s) & (t < b_s)]
    rows = {"horizontal": np.hypot(m[:, 0], m[:, 1]), "down": np.abs(m[:, 2]),
            "velocity": np.linalg.norm(m[:, 3:6], axis=1), "roll/pitch": np.max(np.abs(m[:, 6:8]), axis=1)}
    return {k: float(np.sqrt(np.mean(v ** 2))) for k, v in rows.items()}


@pytest.fixture(scope="module")
def baseline(tmp_path_factory):
    """The same flight without the fault: the GPS error drifts (τ = 300 s), so horizontal position is
    compared with where the unfaulted estimate is at the same moment."""
    r = run_with_faults(tmp_path_factory.mktemp("base"), "hover", START_S + 10.0 + 20.0)
    return r.sim.errors


@pytest.mark.parametrize("seconds", [1.0, 10.0])
def test_saturation_is_reported_and_the_estimate_recovers_within_20_s(tmp_path, baseline, seconds):
    r = run_with_faults(tmp_path, "hover", START_S + seconds + 20.0, wrap=imu_shock(START_S, seconds))
    assert r.sim.imu.stats.saturated > 0.5 * 819.2 * seconds            # the fake clipped, the driver saw it
    assert r.texts.count("IMU fault: saturated, gyro/accel at full scale") == 1
    assert sum(t.startswith("IMU saturation over after") for t in r.texts) == 1
    assert r.sim.bridge.health.saturation_episodes == 1 and not r.sim.bridge.health.imu_saturated
    end = START_S + seconds
    before = window_rms(r.sim.errors, START_S - 5.0, START_S)
    after = window_rms(r.sim.errors, end + 18.0, end + 20.0)
    for key in ("velocity", "roll/pitch"):
        assert after[key] < 2.0 * before[key], (key, before, after)
    # position errors follow the GPS error's drift and the scenario: compare with the unfaulted run
    unfaulted = window_rms(baseline, end + 18.0, end + 20.0)
    for key in ("horizontal", "down"):
        assert after[key] < 2.0 * unfaulted[key], (key, unfaulted, after)
    assert r.table["velocity m/s"][1] < 20.0                            # never ran away (was > 200 m/s)
