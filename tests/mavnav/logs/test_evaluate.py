"""Scoring one replay: the innovation log-likelihood and the errors against the reference."""

import math

import pytest

from mavnav.estimator.status import FusionStatus
from mavnav.logs.evaluate import InnovationScore, ReplayJob, run_replay_job
from mavnav.logs.importers import import_log
from tests.conftest import SHARED_DATA
from tests.mavnav.bridge.harness import config_copy


def test_score_is_the_gaussian_negative_log_likelihood_of_each_component():
    score = InnovationScore()
    score.add(FusionStatus("gps_pos", 1, (1.0, -2.0, 0.5), (4.0, 4.0, 1.0), 0.1, True))
    score.add(FusionStatus("gps_pos", 2, (30.0, 0.0, 0.0), (4.0, 4.0, 1.0), 9.0, False, "gate"))   # counts
    score.add(FusionStatus("mag", 3, (math.nan,), (math.nan,), math.nan, False, "non-finite"))     # never computed
    score.add(FusionStatus("sonar", 4, (0.3,), (0.01,), 1.0, False, "out of range"))
    pairs = [(1.0, 4.0), (-2.0, 4.0), (0.5, 1.0), (30.0, 4.0), (0.0, 4.0), (0.0, 1.0)]
    expected = sum(0.5 * math.log(2 * math.pi * s) + 0.5 * y * y / s for y, s in pairs)
    assert score.count == 6 and set(score.by_sensor) == {"gps_pos"}
    assert score.nll == pytest.approx(expected, rel=1e-12)
    assert score.nis == pytest.approx(sum(y * y / s for y, s in pairs), rel=1e-12)


@pytest.fixture(scope="module")
def ardupilot(tmp_path_factory):
    if not SHARED_DATA.is_dir():
        pytest.skip("../shared/data is absent")
    tmp = tmp_path_factory.mktemp("ap")
    out = tmp / "ap.tlog"
    import_log(SHARED_DATA / "ardupilot" / "uob-2023-07-06_10-12-18.bin", out)
    return config_copy(tmp), out


def test_imported_ardupilot_flight_scores_every_sensor_sanely(ardupilot):
    """The imported log carries 0 Pa before its first barometer reading: that must not become
    the reference pressure (it did: baro innovations of kilometres, NIS ≈ 1e6 per reading)."""
    config, log = ardupilot
    default = run_replay_job(ReplayJob(str(log), str(config)))
    assert default.imu_rate_hz == 25.0 and default.innovations > 3000 and default.resets == 0
    assert set(default.by_sensor) == {"gps_pos", "gps_vel", "mag", "baro"}
    nll, nis, count = default.by_sensor["baro"]
    assert count > 500 and nis / count < 10
    # with the issue-15 front end the default preset meets the real-log target (≤ 1 m RMS against EKF3);
    # the issue-16 hand tuning (accelerometer 1.5 m/s², GPS velocity 0.8 m/s) no longer beats it
    assert default.errors["horizontal position m"][0] < 1.0
