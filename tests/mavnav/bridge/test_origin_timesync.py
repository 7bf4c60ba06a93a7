"""The origin handed to the autopilot, and TIMESYNC both ways, against a pymavlink autopilot (1/1)."""

import dataclasses

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from mavnav.bridge.dialect_ext import timesync_target
from tests.mavnav.bridge.harness import drive, fix_at, joined_texts, settle, two_links


class Autopilot:
    """Heartbeats at 1 Hz while ``alive``; answers SET_GPS_GLOBAL_ORIGIN with GPS_GLOBAL_ORIGIN (moved by
    ``offset_e7`` to play an autopilot that keeps its own); answers TIMESYNC with its clock ``ahead_ns``."""

    def __init__(self, peer, clock, offset_e7: int = 0, ahead_ns: int = 5_000_000_000) -> None:
        self.peer, self.clock, self.offset_e7, self.ahead_ns = peer, clock, offset_e7, ahead_ns
        self.alive = True
        self._next = 0
        self._seen = 0

    def __call__(self, t_us: int) -> None:
        if self.alive and t_us >= self._next:
            self._next = t_us + 1_000_000
            self.peer.mav.heartbeat_send(mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 4)
        self.peer.drain(0.0)
        for msg in self.peer.received[self._seen:]:
            if msg.get_type() == "SET_GPS_GLOBAL_ORIGIN":
                self.peer.mav.gps_global_origin_send(msg.latitude + self.offset_e7, msg.longitude, msg.altitude, 0)
            elif msg.get_type() == "TIMESYNC" and msg.tc1 == 0 and msg.get_srcComponent() == 191:
                self.peer.mav.timesync_send(self.clock.now_us() * 1000 + self.ahead_ns, msg.ts1)
        self._seen = len(self.peer.received)


def test_origin_goes_to_the_autopilot_after_the_first_fix_and_again_after_it_reboots(tmp_path):
    with two_links(tmp_path) as (autopilot, gcs, clock, bridge):
        ap = Autopilot(autopilot, clock)
        drive(bridge, clock, 3.0, peers=[gcs], on_pump=ap, pump_every_s=0.01)
        sent = autopilot.of("SET_GPS_GLOBAL_ORIGIN")
        assert len(sent) == 1
        fix = fix_at(0)
        o = sent[0]
        assert (o.target_system, o.latitude, o.longitude) == (1, round(fix.lat_deg * 1e7), round(fix.lon_deg * 1e7))
        assert o.altitude == pytest.approx((fix.alt_msl_m - 0.70) * 1000, abs=30)     # the ground below, MSL
        assert len(autopilot.of("SET_HOME_POSITION")) == 1                          # it had no home
        assert "origin set on the autopilot" in joined_texts(gcs.of("STATUSTEXT"))
        ap.alive = False
        drive(bridge, clock, 4.0, peers=[gcs], on_pump=ap, pump_every_s=0.01)
        ap.alive = True
        drive(bridge, clock, 2.0, peers=[gcs], on_pump=ap, pump_every_s=0.01)
        assert len(autopilot.of("SET_GPS_GLOBAL_ORIGIN")) == 2


def test_an_autopilot_keeping_another_origin_is_reported(tmp_path):
    with two_links(tmp_path) as (autopilot, gcs, clock, bridge):
        ap = Autopilot(autopilot, clock, offset_e7=10_000)                 # 0.001° ≈ 111 m north
        drive(bridge, clock, 3.0, peers=[gcs], on_pump=ap, pump_every_s=0.01)
        assert "autopilot keeps another origin, 111 m from ours" in joined_texts(gcs.of("STATUSTEXT"))


def test_timesync_reply_names_the_requester_and_our_requests_measure_the_link(tmp_path):
    with two_links(tmp_path) as (autopilot, gcs, clock, bridge):
        ap = Autopilot(autopilot, clock)
        autopilot.mav.timesync_send(0, 42)
        settle(bridge, clock, [gcs], 0.05)
        drive(bridge, clock, 3.0, peers=[gcs], on_pump=ap, pump_every_s=0.01)
        replies = [m for m in autopilot.of("TIMESYNC") if m.get_srcComponent() == 191 and m.tc1 != 0]
        assert [r.ts1 for r in replies] == [42] and timesync_target(replies[0]) == (1, 1)
        requests = [m for m in autopilot.of("TIMESYNC") if m.get_srcComponent() == 191 and m.tc1 == 0]
        assert len(requests) >= 2 and all(timesync_target(m) == (1, 1) for m in requests)
        # simulated time runs faster than the sockets: a round trip is a few 10 ms pumps
        rtt_us = bridge.timesync.rtt_us
        assert 0 < rtt_us <= 300_000 and bridge.timesync.replies >= 2
        assert bridge.timesync.offset_ns == pytest.approx(5e9, abs=rtt_us * 1000)
        assert "timesync rtt" in bridge.timesync.summary()
        # our replies stay on the autopilot's link: the GCS never sees them
        assert not [m for m in gcs.of("TIMESYNC") if m.get_srcComponent() == 191]


def test_a_filter_restarted_by_command_tells_the_autopilot_its_new_origin(tmp_path):
    """MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN restarts our filter, which takes a new origin from the next
    fix (metres from the old one, by GPS noise): the autopilot must get it, as after a real restart."""
    with two_links(tmp_path) as (autopilot, gcs, clock, bridge):
        ap = Autopilot(autopilot, clock)
        drive(bridge, clock, 3.0, peers=[gcs], on_pump=ap, pump_every_s=0.01)
        assert len(autopilot.of("SET_GPS_GLOBAL_ORIGIN")) == 1
        gcs.mav.command_long_send(1, 191, mavlink2.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 0, 0, 1, 0, 0, 0, 0, 0)

        def moved(t):                                   # 22 m north of the first origin
            return dataclasses.replace(fix_at(t), lat_deg=fix_at(t).lat_deg + 0.0002)
        drive(bridge, clock, 4.0, peers=[gcs], on_pump=ap, pump_every_s=0.01, gps=moved)
        assert [a.result for a in gcs.of("COMMAND_ACK")] == [mavlink2.MAV_RESULT_ACCEPTED]
        sent = autopilot.of("SET_GPS_GLOBAL_ORIGIN")
        assert len(sent) == 2 and sent[1].latitude == round(moved(0).lat_deg * 1e7)
