"""UDP flood on the wall clock (`--realtime`) and the one-hour soak: `make soak` (pytest -m soak)."""

import pytest

from tests.reliability.load import flood, soak


@pytest.mark.soak
def test_udp_flood_of_10k_messages_per_second(tmp_path):
    r = flood(tmp_path, 10.0)
    assert r["rate_sent"] > 9000
    assert r["imu_lost"] == 0                     # by the fake's count, on the wall clock
    assert r["odometry_hz"] >= 29.0


@pytest.mark.soak
def test_one_simulated_hour_is_flat(tmp_path):
    r = soak(tmp_path)
    assert r["rss_growth_mb"] <= 5.0 and r["all_spd"]
    assert max(r["odom_hz"]) - min(r["odom_hz"]) < 1.0
