"""A record made with a rotated IMU (imu.rotation = YAW_45) replays bit-identically too: the
replay snaps the values onto the chip's LSBs in the chip's axes, not the body's."""

import pytest

from mavnav.config import load_config
from mavnav.logs.replay import replay
from tests.mavnav.bridge.harness import config_copy
from tests.mavnav.logs.test_replay import payloads, record_hover


@pytest.mark.parametrize("rotation", ["YAW_45"])
def test_a_rotated_record_replays_bit_identically(tmp_path, rotation):
    config = load_config(config_copy(tmp_path, {"[imu]\n": f'[imu]\nrotation = "{rotation}"\n'}))
    live = tmp_path / "live.tlog"
    record_hover(config, live, 6.0)
    out = tmp_path / "replayed.tlog"
    replay(config, live, out)
    a, b = payloads(live, "ODOMETRY"), payloads(out, "ODOMETRY")
    assert len(a) > 50 and a == b
