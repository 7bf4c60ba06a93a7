"""The fake autopilot's two profiles: realistic traffic, and "fused" only for what the real one fuses."""

import collections
import os

import pytest
from pymavlink.dialects.v20 import ardupilotmega as apm

from mavnav.config import load_config
from mavnav.drivers.clock import SteppedClock
from mavnav.logs.tlog import read_tlog
from mavnav.sitl.autopilot import FakeAutopilot
from mavnav.sitl.runner import SitlOptions, SitlRun
from tests.mavnav.bridge.harness import config_copy

PX4_PROFILE = {'profile = "ardupilot"': 'profile = "px4"'}


def sitl(tmp_path, fake, replace=None, duration=6.0, before=None):
    config = load_config(config_copy(tmp_path, replace))
    sim = SitlRun(config, SitlOptions("hover", duration, 0.0, 3, gcs="", status=False, fake_autopilot=fake))
    try:
        if before is not None:
            before(sim)
        sim.run()
        sim.autopilot.pump()
        line = sim.navigator.status_line()
    finally:
        sim.close()
    return sim, line


@pytest.mark.parametrize("fake,replace", [("ardupilot", None), ("px4", PX4_PROFILE)])
def test_the_matching_profile_is_fused(tmp_path, fake, replace):
    sim, line = sitl(tmp_path, fake, replace)
    assert " fused " in line and "not fused" not in line, line
    assert sim.autopilot.fused and sim.bridge.autopilot.fused
    if fake == "ardupilot":
        assert "EKF3 IMU0 is using external nav data" in sim.autopilot.texts_sent
        # at default stream rates ArduPilot sends no EKF_STATUS_REPORT on a companion port: we ask
        asked = [(c.command, c.param1) for c in sim.autopilot.of("COMMAND_LONG")]
        assert asked.count((apm.MAV_CMD_SET_MESSAGE_INTERVAL, 193.0)) == 1
    assert "timesync rtt" in line


def test_px4_frames_sent_to_ardupilot_are_silently_not_fused(tmp_path):
    sim, line = sitl(tmp_path, "ardupilot", PX4_PROFILE)
    assert "not fused" in line, line
    assert not sim.autopilot.fused and sim.bridge.autopilot.fused is False
    assert "PreArm: VisOdom: not healthy" in sim.autopilot.texts_sent
    assert {o.frame_id for o in sim.autopilot.of("ODOMETRY")} == {apm.MAV_FRAME_LOCAL_NED}


def test_px4_fusion_follows_its_parameters(tmp_path):
    def switch_off(sim):
        def off():
            sim.autopilot.params["EKF2_EV_CTRL"] = (0, apm.MAV_PARAM_TYPE_INT32)
        sim.loop.every(1e15, off, sim.clock.now_us() + 4_000_000, priority=0)
    sim, line = sitl(tmp_path, "px4", PX4_PROFILE, duration=7.0, before=switch_off)
    assert "not fused" in line and not sim.autopilot.fused


def test_after_the_autopilot_reboots_our_origin_is_sent_again(tmp_path):
    def reboot(sim):
        sim.loop.every(1e15, sim.autopilot.reboot, sim.clock.now_us() + 4_000_000, priority=0)
    sim, _ = sitl(tmp_path, "ardupilot", duration=12.0, before=reboot)
    origins = sim.autopilot.of("SET_GPS_GLOBAL_ORIGIN")
    assert len(origins) == 2 and sim.autopilot.origin == (origins[-1].latitude, origins[-1].longitude,
                                                          origins[-1].altitude)
    assert sim.bridge.origin.confirmed


def fake_output(name: str, seconds: float, send: bytes = b"") -> list:
    """Run a fake alone on a stepped clock; parse what it writes to the pty."""
    clock = SteppedClock(1_000_000_000)
    fake = FakeAutopilot(clock, name)
    parser = apm.MAVLink(None)
    parser.robust_parsing = True
    out = []
    os.set_blocking(fake._slave_fd, False)      # we stand on the bridge's end of the pty
    try:
        if send:
            os.write(fake._slave_fd, send)
        for _ in range(round(seconds / 0.005)):
            clock.advance_us(5_000)
            fake.pump()
            try:
                while data := os.read(fake._slave_fd, 65536):
                    out += [(clock.now_us(), m) for m in parser.parse_buffer(data) or []]
                    if len(data) < 65536:
                        break
            except BlockingIOError:
                pass
    finally:
        fake.close()
    return out


def test_px4_streams_what_the_capture_shows_at_its_rates(shared_data):
    frames = list(read_tlog(shared_data / "autopilot" / "px4-1.16-companion-link.tlog"))
    span = (frames[-1][0] - frames[0][0]) / 1e6
    captured = collections.Counter(m.get_type() for _, m in frames if m.get_srcSystem() in (1, 0)
                                   and m.get_srcComponent() in (1, 0))
    out = fake_output("px4", 20.0)
    ours = collections.Counter(m.get_type() for _, m in out)
    for kind, n in captured.items():
        rate = n / span
        # Remote ID and PING are not modelled; HOME_POSITION needs a home, which the capture's PX4 had
        # from its own GPS and the fake (GPS off, as in the recipe) gets only from SET_HOME_POSITION
        if kind.startswith("UNKNOWN_") or kind in ("OPEN_DRONE_ID_LOCATION", "OPEN_DRONE_ID_SYSTEM", "PING",
                                                   "HOME_POSITION"):
            continue
        assert ours[kind] / 20.0 == pytest.approx(rate, rel=0.35, abs=0.3), kind
    assert {"UNKNOWN_8", "UNKNOWN_380"} <= set(ours)


def test_each_fake_answers_its_own_parameter_list():
    request = apm.MAVLink(None, 255, 190).param_request_list_encode(1, 1).pack(apm.MAVLink(None, 255, 190))
    for name in ("ardupilot", "px4"):
        values = [m for _, m in fake_output(name, 1.0, request) if m.get_type() == "PARAM_VALUE"]
        listed = [v for v in values if v.param_index != 65535]
        assert len(listed) == listed[0].param_count == len({v.param_index for v in listed})
        names = {v.param_id for v in listed}
        assert ({"VISO_TYPE", "EK3_SRC1_POSXY", "RNGFND1_MIN"} if name == "ardupilot"
                else {"EKF2_EV_CTRL", "EKF2_EV_DELAY", "EKF2_EV_QMIN"}) <= names
