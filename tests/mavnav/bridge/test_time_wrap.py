"""uint32 time fields wrap as MAVLink says (time_boot_ms rolls over after 2³² ms, 49.7 days)."""

from mavnav.bridge import convert
from mavnav.bridge.app import build_bridge
from mavnav.bridge.links import UdpLink, parse_url
from mavnav.config import load_config
from mavnav.drivers.clock import SteppedClock
from tests.mavnav.bridge.harness import Peer, config_copy, drive, free_udp_port

WRAP_MS = 1 << 32


def test_time_boot_ms_is_the_ms_clock_modulo_2_to_the_32():
    assert convert.time_boot_ms(0) == 0
    assert convert.time_boot_ms(WRAP_MS * 1000 - 1) == WRAP_MS - 1
    assert convert.time_boot_ms(WRAP_MS * 1000) == 0
    assert convert.time_boot_ms(WRAP_MS * 1000 + 12_345_678) == 12_345


def test_after_49_7_days_every_output_still_packs_and_wraps(tmp_path):
    """The injected clock starts 2³² ms + 10 s after boot: ATTITUDE_QUATERNION used to raise
    struct.error on every sample; ODOMETRY's uint64 time_usec keeps counting."""
    port = free_udp_port()
    gcs = Peer(f"udpin:127.0.0.1:{port}")
    link = UdpLink(parse_url(f"udpout:127.0.0.1:{port}"))
    clock = SteppedClock(WRAP_MS * 1000 + 10_000_000)
    bridge = build_bridge(load_config(config_copy(tmp_path)), clock, [link])
    try:
        drive(bridge, clock, 3.0, peers=[gcs])
        gcs.drain(0.3)
    finally:
        gcs.close()
        link.close()
    att, dist, odom = gcs.of("ATTITUDE_QUATERNION"), gcs.of("DISTANCE_SENSOR"), gcs.of("ODOMETRY")
    assert len(att) > 50 and len(dist) > 20 and len(odom) > 30
    assert all(10_000 <= m.time_boot_ms <= 14_000 for m in att + dist)      # wrapped: seconds after the roll-over
    assert all(m.time_usec > WRAP_MS * 1000 for m in odom)                 # uint64: not wrapped
    last = odom[-1]
    assert any(m.time_boot_ms == convert.time_boot_ms(last.time_usec) for m in att)
