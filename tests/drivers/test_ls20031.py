import os

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavnav.drivers import nmea
from mavnav.drivers.clock import SteppedClock
from mavnav.drivers.linux import DeviceError, serial_opener
from mavnav.drivers.ls20031 import Ls20031
from mavnav.sitl.devices.ls20031 import FakeLs20031, FakeSerialLink, TrueFix
from mavnav.sitl.devices.pty_link import PtyLink


def make(**kwargs):
    clock = SteppedClock(0)
    device = FakeLs20031(clock)
    link = FakeSerialLink(device)
    gps = Ls20031(link, clock, **kwargs)
    return clock, device, link, gps


def run(clock, gps, seconds, step_us=10_000, pump=None):
    fixes = []
    for _ in range(round(seconds * 1e6 / step_us)):
        clock.advance_us(step_us)
        if pump:
            pump()
        fixes += gps.poll()
    return fixes


def test_configures_baud_then_sentences_then_rate_and_streams_fixes():
    clock, device, link, gps = make(latency_ms=80)
    fixes = run(clock, gps, 3.0)
    assert gps.state == "running" and device.baud == 115200
    assert link.opens == [9600, 115200, 115200]
    # PMTK251 at 9600 switches it; the second, sent at 115200 for a receiver already there, is harmless
    assert device.received == [nmea.pmtk_baud(115200).strip()] * 2 + [nmea.pmtk_output(True).strip(),
                                                                        nmea.pmtk_rate(10).strip()]
    assert gps.stats.acks == 2 and gps.stats.missing_acks == 0 and not gps.events
    assert len(fixes) >= 25                                   # 10 Hz
    f = fixes[-1]
    assert f.lat_deg == pytest.approx(-22.0064, abs=1e-6) and f.lon_deg == pytest.approx(-47.8972, abs=1e-6)
    assert f.alt_msl_m == 856.0 and f.height_m == pytest.approx(850.2)
    assert f.speed_m_s == 0.0 and f.satellites == 9 and f.hdop == 0.9
    assert f.rx_t_us - f.t_us == 80_000


def test_gga_only_has_no_velocity_and_rmc_gives_speed_and_course():
    clock, device, _, gps = make(with_rmc=False)
    assert all(f.speed_m_s is None for f in run(clock, gps, 2.0)[-5:])
    clock, device, _, gps = make()
    device.set_fix(TrueFix(speed_m_s=3.0, course_deg=90.0))
    f = run(clock, gps, 2.0)[-1]
    assert f.speed_m_s == pytest.approx(3.0, abs=0.01) and f.course_deg == 90.0


def test_no_fix_sentences_never_make_a_fix():
    clock, device, _, gps = make()
    device.set_fix(TrueFix(quality=0))
    assert run(clock, gps, 2.0) == []
    assert gps.stats.no_fix >= 10


def test_missing_ack_is_reported_and_the_driver_goes_on():
    clock, device, _, gps = make(ack_timeout_s=0.2, ack_retries=2)
    original = device._command

    def deaf_to_220(line):
        if "PMTK220" not in line:
            original(line)
    device._command = deaf_to_220
    fixes = run(clock, gps, 3.0)
    assert gps.state == "running" and gps.stats.missing_acks == 1
    assert list(gps.events) == ["GPS: no ack for PMTK220 after 3 tries"]
    assert fixes   # still streaming GGA at the default 1 Hz


def test_refused_command_is_reported():
    clock, device, _, gps = make()
    original = device._command
    device._command = lambda line: device._reply("PMTK001,314,2") if "PMTK314" in line else original(line)
    run(clock, gps, 2.0)
    assert "GPS: PMTK314 refused (action failed)" in gps.events


def test_bad_lines_are_dropped_and_counted():
    clock, device, link, gps = make()
    run(clock, gps, 1.5)
    good = nmea.sentence("GPGGA,000009.000,2200.3840,S,04753.8320,W,1,09,0.90,856.0,M,-5.8,M,,")
    noise = [good[:-5] + b"00\r\n", good[:30] + b"\r\n", b"\x00\x01\xfe\xff" * 10 + b"\r\n",
             good.replace(b"*", b"")]
    empty_fields = nmea.sentence("GPGGA,000009.000,,,,,1,09,0.90,,M,,M,,")   # checksummed, but no position
    before_fixes, before_bad, before_no_fix = gps.stats.fixes, gps.bad_lines, gps.stats.no_fix
    gps._port._rx += b"".join(noise) + empty_fields
    gps.poll()
    assert gps.stats.fixes == before_fixes
    assert gps.bad_lines - before_bad == len(noise)
    assert gps.stats.no_fix - before_no_fix == 1


def test_port_vanishing_backs_off_and_reconfigures():
    clock, device, link, gps = make()
    run(clock, gps, 2.0)
    link.unplugged = True
    device.power_cycle()          # the receiver lost power too: back to 9600 bd
    run(clock, gps, 3.0)
    assert gps.state == "backoff" and gps.stats.reconnects >= 2
    link.unplugged = False
    fixes = run(clock, gps, 8.0)
    assert gps.state == "running" and device.baud == 115200 and len(fixes) > 20
    assert any("port lost" in e for e in gps.events)


def test_real_pty_unplug_and_reconnect(tmp_path):
    clock = SteppedClock(0)
    device = FakeLs20031(clock)
    link = PtyLink(device, tmp_path / "ttyGPS")
    gps = Ls20031(serial_opener(str(link.path)), clock)
    try:
        fixes = run(clock, gps, 3.0, pump=link.pump)
        assert gps.state == "running" and device.baud == 115200 and len(fixes) > 10
        link.unplug()
        run(clock, gps, 1.0, pump=link.pump)
        assert gps.state == "backoff" and gps.stats.reconnects >= 1
        link.replug()
        fixes = run(clock, gps, 8.0, pump=link.pump)
        assert gps.state == "running" and len(fixes) > 10
    finally:
        gps.close()
        link.close()


def test_missing_device_names_path_and_cause(tmp_path):
    with pytest.raises(DeviceError, match=r"ttyNOPE: not found .*UART"):
        serial_opener(str(tmp_path / "ttyNOPE"))(9600)


@pytest.mark.skipif(os.geteuid() == 0, reason="root opens a mode-000 file: permission checks need a non-root user")
def test_forbidden_device_names_path_and_group(tmp_path):
    tty = tmp_path / "ttyLOCKED"
    tty.write_bytes(b"")
    tty.chmod(0)
    with pytest.raises(DeviceError, match=r"ttyLOCKED: permission denied .*dialout"):
        serial_opener(str(tty))(9600)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=600))
def test_random_bytes_never_raise_and_never_make_a_fix(data):
    clock, device, link, gps = make()
    run(clock, gps, 0.3)
    device.silent = True
    gps._port.read(1 << 16)        # drain what the fake already queued
    gps._port._rx += data
    assert gps.poll() == []


def _epoch_shapes(types):
    """Sentence types cut into epochs at each GGA: [('GGA', 'GSA', 'RMC', 'ZDA'), ...]."""
    shapes, current = [], []
    for kind in types:
        if kind == "GGA" and current:
            shapes.append(tuple(current))
            current = []
        current.append(kind)
    return shapes


def test_fake_sends_what_the_mt3339_sends_for_the_same_pmtk314(shared_data):
    capture = [line[3:6] for line in (shared_data / "nmea" / "mt3339.log").read_text().splitlines()
               if line.startswith("$GP")]
    clock = SteppedClock(0)
    device = FakeLs20031(clock)
    device.receive(nmea.sentence("PMTK314,0,1,0,1,1,5,0,0,0,0,0,0,0,0,0,0,0,1,0"), 9600)   # the capture's set
    assert device.transmit(9600) == b""        # the ack is still on the wire (9600 bd)
    wire = b""
    for _ in range(31):
        clock.advance_us(1_000_000)
        wire += device.transmit(9600)
    lines = wire.decode().split("\r\n")
    types = [line[3:6] for line in lines if line.startswith("$GP")]
    want, got = _epoch_shapes(capture), _epoch_shapes(types)
    assert set(got) == set(want) == {("GGA", "GSA", "RMC", "ZDA"), ("GGA", "GSA", "GSV", "GSV", "GSV", "RMC", "ZDA")}
    assert [len(s) > 4 for s in got[:10]] == [True] + [False] * 4 + [True] + [False] * 4   # GSV every 5th


def test_boot_defaults_and_the_driver_configuration():
    clock, device, _, gps = make()
    clock.advance_us(1_000_000)
    boot = [line[3:6] for line in device.transmit(9600).decode().split("\r\n") if line.startswith("$GP")]
    assert boot == ["GGA", "GSA", "GSV", "GSV", "GSV", "RMC", "VTG"]   # PMTK314 default 0,1,1,1,1,5
    fixes = run(clock, gps, 3.0)
    assert device.output == {"GLL": 0, "RMC": 1, "VTG": 0, "GGA": 1, "GSA": 0, "GSV": 0, "ZDA": 0}
    assert fixes[-1].speed_m_s is not None and gps.stats.velocity_missing == 0   # GGA first, RMC paired
