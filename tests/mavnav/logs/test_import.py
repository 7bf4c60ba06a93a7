"""Import of the shared real logs (skipped when ../shared/data is absent)."""

import math

import numpy as np
import pytest

from mavnav.config import load_config
from mavnav.logs.compare import differences, estimate_track, reference_track
from mavnav.logs.importers import import_log
from mavnav.logs.replay import replay
from mavnav.logs.tlog import read_tlog
from tests.mavnav.bridge.harness import config_copy


def messages(path, kind):
    return [m for _, m in read_tlog(path) if m.get_type() == kind]


def test_px4_ulog_sample(shared_data, tmp_path):
    out = tmp_path / "px4.tlog"
    result = import_log(shared_data / "px4" / "sample_log_small.ulg", out)
    assert result.counts["HIGHRES_IMU"] == 1298 and result.counts["GPS_RAW_INT"] == 32
    assert result.counts["LOCAL_POSITION_NED"] == 636 and result.counts["ATTITUDE_QUATERNION"] == 1298
    imu = messages(out, "HIGHRES_IMU")
    g = np.mean([math.sqrt(m.xacc ** 2 + m.yacc ** 2 + m.zacc ** 2) for m in imu[:100]])
    assert g == pytest.approx(9.8, abs=0.3)                                    # m/s², at rest before the hop
    assert imu[-1].abs_pressure > 900 and imu[-1].fields_updated & 0x3F == 0x3F   # hPa
    gps = messages(out, "GPS_RAW_INT")[-1]
    assert abs(gps.lat / 1e7) < 90 and gps.satellites_visible > 5 and gps.fix_type >= 3
    assert all(m.get_srcComponent() == 1 for m in imu[:10])


def test_px4_ulog_with_distance_sensor_and_replay_compare(shared_data, tmp_path):
    out = tmp_path / "esc.tlog"
    result = import_log(shared_data / "px4" / "esc_status_log.ulg", out)
    dist = messages(out, "DISTANCE_SENSOR")
    assert result.counts["DISTANCE_SENSOR"] == 361 and 40 <= min(d.current_distance for d in dist) <= 50
    assert max(d.current_distance for d in dist) > 1200 and {d.orientation for d in dist} == {25}
    gps = messages(out, "GPS_RAW_INT")
    assert 47.0 < gps[0].lat / 1e7 < 48.0 and 8.0 < gps[0].lon / 1e7 < 9.0     # Zurich


def test_ardupilot_dataflash(shared_data, tmp_path):
    out = tmp_path / "ap.tlog"
    result = import_log(shared_data / "ardupilot" / "uob-2023-07-06_10-12-18.bin", out)
    assert result.counts["HIGHRES_IMU"] == 2450 and result.counts["GPS_RAW_INT"] == 490
    assert result.counts["LOCAL_POSITION_NED"] == 981 and not result.warnings or result.warnings == []
    imu = messages(out, "HIGHRES_IMU")
    assert np.mean([m.zacc for m in imu[:25]]) == pytest.approx(-9.7, abs=0.3)
    assert 0.2 < math.hypot(imu[50].xmag, imu[50].ymag, imu[50].zmag) < 0.7    # gauss (from mGauss)
    assert imu[50].abs_pressure == pytest.approx(1012.2, abs=2)                 # hPa (from Pa)
    gps = messages(out, "GPS_RAW_INT")[0]
    assert 52.5 < gps.lat / 1e7 < 53.0 and -4.5 < gps.lon / 1e7 < -3.5            # Wales coast
    config = load_config(config_copy(tmp_path))
    replayed = tmp_path / "ap_out.tlog"
    assert replay(config, out, replayed).imu == 2450
    table, _ = differences(estimate_track(replayed), reference_track(out), align="start")
    assert table["roll/pitch deg"][0] < 10 and table["yaw deg"][0] < 10         # same vehicle, same attitude


def test_corrupt_ulog_warns_and_a_log_without_sensors_is_not_an_error(shared_data, tmp_path):
    result = import_log(shared_data / "px4" / "corrupt_actuator_armed_wrong_size.ulg", tmp_path / "c.tlog")
    assert any("corruption" in w for w in result.warnings) and "no GPS" in result.warnings


def test_not_a_log_is_a_clear_error(tmp_path):
    path = tmp_path / "x.txt"
    path.write_text("hello")
    with pytest.raises(ValueError, match="neither a PX4 ULog nor"):
        import_log(path, tmp_path / "x.tlog")
