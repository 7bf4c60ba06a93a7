"""MAVLink 2 signing as the spec says, where pymavlink 2.4.50 does not: each test is one finding."""

import hashlib
import os

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from mavnav.bridge.links import UdpLink, parse_url
from mavnav.bridge.signing import (
    SIGNING_EPOCH_US,
    TIMESTAMP_MAX,
    Signer,
    SigningError,
    load_signing_key,
    read_timestamp,
    signature,
    signing_units,
    write_signing_key,
)
from tests.mavnav.bridge.harness import Peer, drive, free_udp_port, is_signed, make_bridge

REAL32 = mavlink2.MAV_PARAM_TYPE_REAL32
KEY_LINE = 'params_file = "sitl-params.toml"\nsigning_key_file = "key"'
NOW_US = 1_765_000_000_000_000      # 2025-12-06, a wall clock for the Signer unit tests


def two_links(tmp_path, extra: str = ""):
    """Bridge with an autopilot link (policy off) and a GCS link (required), each to a pymavlink peer."""
    (tmp_path / "config").mkdir(exist_ok=True)
    key = write_signing_key(tmp_path / "config" / "key", "correct horse battery staple")
    ap_port, gcs_port = free_udp_port(), free_udp_port()
    autopilot = Peer(f"udpin:127.0.0.1:{ap_port}", source_system=1, source_component=1)
    gcs = Peer(f"udpin:127.0.0.1:{gcs_port}")
    links = [UdpLink(parse_url(f"udpout:127.0.0.1:{ap_port}")), UdpLink(parse_url(f"udpout:127.0.0.1:{gcs_port}"))]
    clock, _, bridge = make_bridge(tmp_path, links, {'params_file = "sitl-params.toml"': KEY_LINE + extra})
    return key, autopilot, gcs, clock, bridge


def pump(bridge, clock, peers, seconds=0.3):
    drive(bridge, clock, seconds, peers=peers, pump_every_s=0.01)
    for p in peers:
        p.drain(0.1)


def test_a_forged_frame_stamped_2_48_minus_1_does_not_lock_the_gcs_out(tmp_path):
    key, autopilot, gcs, clock, bridge = two_links(tmp_path)
    gcs.conn.setup_signing(key, sign_outgoing=True)
    pump(bridge, clock, [autopilot, gcs])
    forger = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    forger.signing.secret_key, forger.signing.sign_outgoing = os.urandom(32), True
    forger.signing.link_id, forger.signing.timestamp = gcs.mav.signing.link_id, TIMESTAMP_MAX - 1
    frame = forger.param_set_encode(1, 191, b"EKF_SONAR_SIG", 0.09, REAL32).pack(forger)
    for _ in range(3):                                  # the GCS's own stream: same ids, same link id
        bridge.on_link_data(bridge.links[1], frame)
    assert bridge.codec.stats.refused["bad signature"] >= 1
    gcs.mav.param_set_send(1, 191, b"EKF_SONAR_SIG", 0.05, REAL32)
    pump(bridge, clock, [autopilot, gcs])
    assert bridge.ekf.params.sonar_sigma_m == pytest.approx(0.05)        # the real GCS still gets in
    assert bridge.codec.signer.timestamp < TIMESTAMP_MAX // 2             # and our own clock did not jump


def raw_frame(msg_id: int, payload: bytes, system_id=255, component_id=190, crc=b"\x00\x00") -> bytes:
    return bytes([0xFD, len(payload), 0, 0, 7, system_id, component_id]) + msg_id.to_bytes(3, "little") + payload + crc


def signed_raw(key: bytes, msg_id: int, payload: bytes, timestamp: int, link_id=3) -> bytes:
    body = bytearray(raw_frame(msg_id, payload))
    body[2] = 0x01
    signed_part = bytes(body) + bytes([link_id]) + timestamp.to_bytes(6, "little")
    return signed_part + signature(key, signed_part)


DEVICE_OP_WRITE = 11001          # ArduPilot dialect: writes a register on an autopilot bus


def test_unknown_ids_and_broken_crcs_are_not_forwarded_when_signing_is_required(tmp_path):
    key, autopilot, gcs, clock, bridge = two_links(tmp_path)
    pump(bridge, clock, [autopilot, gcs])
    autopilot.received.clear()
    hb = bytearray(gcs.mav.heartbeat_encode(6, 8, 0, 0, 4).pack(gcs.mav))
    hb[-1] ^= 0xFF                                       # allowed unsigned (radios), but a broken CRC
    for frame in (raw_frame(DEVICE_OP_WRITE, b"\x01" * 40), raw_frame(42424, b"\x02" * 10), bytes(hb)):
        bridge.on_link_data(bridge.links[1], frame)
    pump(bridge, clock, [autopilot, gcs])
    def from_gcs():       # (pymavlink leaves an unknown message's source ids at 0)
        return [m.get_type() for m in autopilot.received if m.get_srcSystem() in (0, 255)]
    assert from_gcs() == []                              # nothing of the GCS's got through
    assert bridge.codec.stats.refused["unsigned"] >= 2
    now = bridge.codec.signer.timestamp
    bridge.on_link_data(bridge.links[1], signed_raw(key, DEVICE_OP_WRITE, b"\x01" * 40, now))
    pump(bridge, clock, [autopilot, gcs])
    assert from_gcs() == [f"UNKNOWN_{DEVICE_OP_WRITE}"]                   # signed: authentic, forwarded


def test_our_timestamp_keeps_up_with_the_wall_clock_so_a_late_receiver_accepts_us():
    wall = [NOW_US]
    signer = Signer(os.urandom(32), lambda: wall[0])
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=191)
    frames = []
    for k in range(276):                                # 276 frames over 100 s
        wall[0] = NOW_US + round(k * 100e6 / 276)
        unsigned = bytearray(mav.heartbeat_encode(18, 8, 0, 0, 4).pack(mav))
        unsigned[2] |= 1
        crc = mavlink2.x25crc(bytes(unsigned[1:-2]) + bytes([mavlink2.MAVLink_heartbeat_message.crc_extra])).crc
        frames.append((wall[0], signer.sign(bytes(unsigned[:-2]) + crc.to_bytes(2, "little"), 0)))
    receiver = mavlink2.MAVLink(None)
    receiver.robust_parsing = True                      # refused frames come back as BAD_DATA
    receiver.signing.secret_key = signer._key
    receiver.signing.timestamp = signing_units(NOW_US + 79_000_000)   # it starts 79 s after us
    late = [f for t, f in frames if t >= NOW_US + 79_000_000]
    accepted = sum(m.get_type() == "HEARTBEAT" for f in late for m in receiver.parse_buffer(f) or [])
    assert len(late) > 50 and accepted == len(late)
    stamps = [int.from_bytes(f[-12:-6], "little") for _, f in frames]
    assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False))
    assert all(s >= signing_units(t) for s, (t, _) in zip(stamps, frames, strict=True))


def test_timestamp_is_persisted_ahead_so_a_restart_without_a_clock_never_repeats_one(tmp_path):
    state = tmp_path / "signing-timestamp"
    key = os.urandom(32)
    wall = [NOW_US]
    first = Signer(key, lambda: wall[0], state)
    sent = []
    for k in range(5000):                               # 150 s of frames: past the 60 s reserved at start
        wall[0] = NOW_US + k * 30_000
        sent.append(first.next_timestamp())
    assert first.reserve.wait(5.0)                     # the writer thread renews it (not the signing path)
    on_disk = read_timestamp(state)
    assert on_disk > max(sent)
    board_without_rtc = Signer(key, lambda: SIGNING_EPOCH_US - 10**15, state)   # clock says 1983
    assert board_without_rtc.next_timestamp() > max(sent)
    assert read_timestamp(state) >= on_disk                                      # the file never goes down
    assert signing_units(SIGNING_EPOCH_US - 10**15) == 0


def test_autopilot_link_can_stay_unsigned_while_the_gcs_link_is_signed(tmp_path):
    key, autopilot, gcs, clock, bridge = two_links(tmp_path)
    pump(bridge, clock, [autopilot, gcs], 1.2)
    autopilot.mav.timesync_send(0, 987654321)          # PX4 sends these unsigned, 10 Hz
    pump(bridge, clock, [autopilot, gcs], 0.3)
    assert autopilot.received and not any(is_signed(m) for m in autopilot.received)
    assert gcs.received and all(is_signed(m) for m in gcs.received)
    assert [m.ts1 for m in autopilot.of("TIMESYNC")] == [987654321]


def test_mavlink1_is_refused_by_default_and_accepted_when_configured(tmp_path):
    v1 = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    frame = v1.param_set_encode(1, 191, b"EKF_SONAR_SIG", 0.05, REAL32).pack(v1, force_mavlink1=True)
    assert frame[0] == 0xFE
    for extra, expected in (("", 0.01), ("\naccept_mavlink1 = true", 0.05)):
        port = free_udp_port()
        link = UdpLink(parse_url(f"udpout:127.0.0.1:{port}"))
        clock, _, bridge = make_bridge(tmp_path / str(len(extra)), [link],
                                       {'params_file = "sitl-params.toml"': 'params_file = "sitl-params.toml"' + extra})
        bridge.on_link_data(link, frame)
        assert bridge.ekf.params.sonar_sigma_m == pytest.approx(expected)
        link.close()


def test_key_file_format_is_one_and_the_same_for_writer_reader_and_mavproxy(tmp_path):
    phrase = "x" * 31                                    # file "x"*31 + "\n" is 32 bytes: still a passphrase
    key = write_signing_key(tmp_path / "phrase", phrase)
    assert (tmp_path / "phrase").stat().st_size == 32
    assert key == load_signing_key(tmp_path / "phrase") == hashlib.sha256(phrase.encode()).digest()  # MAVProxy
    raw = bytes(range(200, 232))
    assert write_signing_key(tmp_path / "raw", key=raw) == raw == load_signing_key(tmp_path / "raw")
    with pytest.raises(SigningError, match="already exists"):
        write_signing_key(tmp_path / "raw", "other")
    os.symlink(tmp_path / "raw", tmp_path / "link")
    with pytest.raises(SigningError, match="cannot open"):
        load_signing_key(tmp_path / "link")


def test_udpin_with_signing_required_admits_a_peer_only_for_a_signed_frame(tmp_path):
    import socket

    from mavnav.bridge.links import open_link
    (tmp_path / "config").mkdir()
    key = write_signing_key(tmp_path / "config" / "key", "pass phrase")
    port = free_udp_port()
    link = open_link(f"udpin:127.0.0.1:{port}")
    clock, _, bridge = make_bridge(tmp_path, [link], {'params_file = "sitl-params.toml"':
                                                      KEY_LINE + '\nautopilot_sign = "required"'})
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.setblocking(False)
    mav = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    sock.sendto(mav.heartbeat_encode(6, 8, 0, 0, 4).pack(mav), ("127.0.0.1", port))   # unsigned: radios may
    drive(bridge, clock, 1.5, pump_every_s=0.05)
    assert len(link.peers) == 0
    with pytest.raises(BlockingIOError):
        sock.recv(65536)                                    # nothing came back
    mav.signing.secret_key, mav.signing.sign_outgoing = key, True
    mav.signing.timestamp = bridge.codec.signer.timestamp
    sock.sendto(mav.heartbeat_encode(6, 8, 0, 0, 4).pack(mav), ("127.0.0.1", port))
    drive(bridge, clock, 1.5, pump_every_s=0.05)
    assert len(link.peers) == 1 and len(sock.recv(65536)) > 0
    sock.close()
    link.close()


def test_keygen_writes_a_passphrase_file_mavproxy_can_use(tmp_path, capsys):
    from mavnav.cli import main
    path = tmp_path / "signing.key"
    assert main(["signing", "keygen", str(path)]) == 0
    phrase = next(line.split(": ", 1)[1] for line in capsys.readouterr().out.splitlines()
                  if line.startswith("passphrase: "))
    assert (path.stat().st_mode & 0o777) == 0o600
    assert load_signing_key(path) == hashlib.sha256(phrase.encode("ascii")).digest()
    assert main(["signing", "keygen", str(path)]) == 1                      # never overwrites a key
    assert main(["signing", "keygen", "--raw", str(tmp_path / "raw.key")]) == 0
    assert len(load_signing_key(tmp_path / "raw.key")) == 32 and (tmp_path / "raw.key").stat().st_size == 32


def test_param_write_signed_only_refuses_unsigned_param_sets_on_a_link_that_accepts_them(tmp_path):
    (tmp_path / "config").mkdir()
    key = write_signing_key(tmp_path / "config" / "key", "pass phrase")
    port = free_udp_port()
    gcs = Peer(f"udpin:127.0.0.1:{port}")
    link = UdpLink(parse_url(f"udpout:127.0.0.1:{port}"))
    clock, _, bridge = make_bridge(tmp_path, [link], {'params_file = "sitl-params.toml"': KEY_LINE +
                                                      '\nautopilot_sign = "accept"\nparam_write = "signed-only"'})
    pump(bridge, clock, [gcs], 1.2)
    gcs.mav.param_set_send(1, 191, b"EKF_SONAR_SIG", 0.05, REAL32)            # unsigned: the link lets it in
    gcs.mav.param_request_read_send(1, 191, b"EKF_SONAR_SIG", -1)             # (reads stay open)
    pump(bridge, clock, [gcs])
    assert bridge.ekf.params.sonar_sigma_m == pytest.approx(0.01)
    assert any(m.param_id == "EKF_SONAR_SIG" for m in gcs.of("PARAM_VALUE"))
    gcs.conn.setup_signing(key, sign_outgoing=True)
    gcs.mav.param_set_send(1, 191, b"EKF_SONAR_SIG", 0.05, REAL32)
    pump(bridge, clock, [gcs])
    assert bridge.ekf.params.sonar_sigma_m == pytest.approx(0.05)
    gcs.close()
    link.close()
