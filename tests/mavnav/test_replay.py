import os

import pytest

from mavnav.config import load_config
from mavnav.replay import replay
from mavnav.tlog import PREFIX, TlogWriter, read_tlog
from sitl.runner import SitlOptions, SitlRun
from tests.mavnav.mavlink.harness import config_copy

os.environ.setdefault("MAVLINK20", "1")


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("rec")
    config = load_config(config_copy(tmp))
    path = tmp / "live.tlog"
    sim = SitlRun(config, SitlOptions("hover", 12.0, 0.0, 5, gcs="", status=False, record=str(path)))
    try:
        sim.run()
    finally:
        sim.close()
    return config, path


def payloads(path, kind, component=191):
    return [bytes(m.get_msgbuf()[10:]) for _, m in read_tlog(path)
            if m.get_type() == kind and m.get_srcComponent() == component]


def test_replay_is_bit_identical_to_the_live_run(recorded, tmp_path):
    config, live = recorded
    out = tmp_path / "replayed.tlog"
    result = replay(config, live, out)
    assert result.imu > 9000 and result.gps > 100 and result.ranges > 90
    for kind in ("ODOMETRY", "ATTITUDE_QUATERNION"):
        a, b = payloads(live, kind), payloads(out, kind)
        assert len(a) > 100 and a == b, kind


def test_record_holds_sensors_outputs_and_truth_in_standard_messages(recorded):
    _, live = recorded
    kinds = {}
    for _, m in read_tlog(live):
        kinds.setdefault((m.get_type(), m.get_srcComponent()), 0)
        kinds[(m.get_type(), m.get_srcComponent())] += 1
    assert kinds[("HIGHRES_IMU", 191)] > 9000 and kinds[("GPS_RAW_INT", 191)] > 100
    assert kinds[("DISTANCE_SENSOR", 191)] > 90 and kinds[("ODOMETRY", 191)] > 300
    assert kinds[("LOCAL_POSITION_NED", 1)] > 100 and kinds[("ATTITUDE_QUATERNION", 1)] > 100   # the truth
    from pymavlink import mavutil
    mavutil.set_dialect("common")
    log = mavutil.mavlink_connection(str(live))            # what mavlogdump/MAVExplorer use
    z = [log.recv_match(type="HIGHRES_IMU").zacc for _ in range(200)]
    assert sum(z) / len(z) == pytest.approx(-9.8, abs=0.2)     # gravity, in m/s²


def test_a_file_cut_mid_frame_replays_up_to_the_cut(recorded, tmp_path):
    config, live = recorded
    data = live.read_bytes()
    cut = tmp_path / "cut.tlog"
    cut.write_bytes(data[: len(data) // 2 + 7])
    whole = sum(1 for _ in read_tlog(live))
    part = sum(1 for _ in read_tlog(cut))
    assert 0.4 * whole < part < 0.6 * whole
    assert replay(config, cut, tmp_path / "out.tlog").imu > 4000


def test_writer_flushes_every_second_of_stamps(tmp_path):
    path = tmp_path / "t.tlog"
    w = TlogWriter(path, flush_us=1_000_000)
    frame = b"\xfd\x00\x00\x00\x00\x01\xbe\x00\x00\x00\xff\xff"
    for k in range(30):
        w.write(k * 100_000, frame)
    on_disk = path.stat().st_size // (PREFIX.size + len(frame))
    assert 20 <= on_disk < 30          # everything older than a second is already on disk
    w.close()
    assert path.stat().st_size == 30 * (PREFIX.size + len(frame))
