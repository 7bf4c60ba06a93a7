"""Links: serial writes that never wait, tcpin, names resolved at open, udpin peer verification."""

import os
import pty
import socket
import time
import tty

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from mavnav.bridge.links import PEER_TIMEOUT_US, LinkError, UdpLink, open_link, parse_url
from mavnav.drivers.queued_port import QueuedPort
from tests.mavnav.bridge.harness import Peer, RawFd, deadline, drive, free_udp_port, make_bridge


def undrained_pty():
    master, slave = pty.openpty()
    tty.setraw(master)
    return master, slave, os.ttyname(slave)


def frames_in(data: bytes) -> tuple[int, int]:
    parser = mavlink2.MAVLink(None)
    parser.robust_parsing = True
    msgs = parser.parse_buffer(data) or []
    return sum(m.get_type() != "BAD_DATA" for m in msgs), sum(m.get_type() == "BAD_DATA" for m in msgs)


def test_serial_link_never_waits_on_an_undrained_uart_and_drops_whole_frames():
    master, slave, path = undrained_pty()
    link = open_link(f"serial:{path}:921600")
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=191)
    frame = mav.heartbeat_encode(18, 8, 0, 0, 4).pack(mav)
    with deadline(5.0, "5000 writes to a UART nobody reads"):   # write_timeout=0.5 took 0.5 s each
        for _ in range(5000):
            link.write(frame)
    assert link.stats.drops > 2000 and link.queue.queued_bytes <= 4096
    assert link.stats.bytes_out + link.stats.drops * len(frame) == 5000 * len(frame)
    os.set_blocking(master, False)
    received = b""
    for _ in range(10_000):                      # drain the far end, flushing our queue as we go
        link.read()
        try:
            received += os.read(master, 65536)
        except BlockingIOError:
            if link.queue.queued_bytes == 0:
                break
    good, bad = frames_in(received)
    assert good * len(frame) == len(received) and bad == 0     # no half frame ever went out
    link.close()
    os.close(master)
    os.close(slave)


def test_queued_port_keeps_a_partly_sent_unit_and_counts_what_it_drops():
    master, slave, _ = undrained_pty()
    os.set_blocking(slave, False)

    port = QueuedPort(RawFd(slave), limit_bytes=1)           # smaller than a unit: a partly sent one must stay
    units = [bytes([i % 251]) * 300 for i in range(400)]
    with deadline(5.0, "queued writes"):
        for unit in units:
            port.write(unit)
    assert port.stats.dropped_writes > 0 and port.stats.queued_bytes <= 300
    os.set_blocking(master, False)
    got = b""
    for _ in range(2000):
        port.flush()
        try:
            got += os.read(master, 65536)
        except BlockingIOError:
            if port.stats.queued_bytes == 0:
                break
    assert len(got) % 300 == 0                  # only whole units arrive
    assert all(got[k:k + 300] == got[k:k + 1] * 300 for k in range(0, len(got), 300))
    assert len(got) // 300 + port.stats.dropped_writes == 400
    os.close(master)
    os.close(slave)


def test_host_names_are_resolved_once_at_open_and_a_bad_one_is_a_clear_error():
    port = free_udp_port()
    link = UdpLink(parse_url(f"udpout:localhost:{port}"))
    assert link._target == ("127.0.0.1", port)          # sendto never sees a name again
    link.close()
    for url in ("udpout:no-such-host.invalid:14550", "tcp:no-such-host.invalid:5760",
                "udpin:no-such-host.invalid:14550", "tcpin:no-such-host.invalid:5760"):
        with pytest.raises(LinkError, match="cannot resolve host 'no-such-host.invalid'"):
            open_link(url)


def test_tcpin_serves_a_ground_station_one_at_a_time(tmp_path):
    port = free_udp_port()
    link = open_link(f"tcpin:127.0.0.1:{port}")
    clock, _, bridge = make_bridge(tmp_path, [link])
    gcs = Peer(f"tcp:127.0.0.1:{port}")
    for _ in range(20):
        drive(bridge, clock, 0.05, peers=[gcs], pump_every_s=0.01)
        time.sleep(0.005)
    gcs.mav.param_request_read_send(1, 191, b"EKF_SONAR_SIG", -1)
    for _ in range(10):
        drive(bridge, clock, 0.05, peers=[gcs], pump_every_s=0.01)
    gcs.drain(0.1)
    assert gcs.of("HEARTBEAT") and "EKF_SONAR_SIG" in [m.param_id for m in gcs.of("PARAM_VALUE")]
    intruder = socket.create_connection(("127.0.0.1", port), timeout=2.0)
    drive(bridge, clock, 0.2, pump_every_s=0.01)
    assert link.stats.refused_peers == 1
    intruder.settimeout(1.0)
    assert intruder.recv(100) == b""                     # closed at once, nothing sent to it
    intruder.close()
    gcs.close()                                          # the GCS goes; the next one is served
    drive(bridge, clock, 0.2, pump_every_s=0.01)
    assert not link.connected
    second = Peer(f"tcp:127.0.0.1:{port}")
    for _ in range(10):
        drive(bridge, clock, 0.05, peers=[second], pump_every_s=0.01)
        time.sleep(0.005)
    second.drain(0.1)
    assert second.of("HEARTBEAT")
    second.close()
    link.close()


class Raw:
    """A plain UDP socket on 127.0.0.1 that counts what comes back."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.sent = self.received = 0

    def send(self, data: bytes, port: int) -> None:
        self.sock.sendto(data, ("127.0.0.1", port))
        self.sent += len(data)

    def drain(self) -> int:
        while True:
            try:
                self.received += len(self.sock.recv(65536))
            except BlockingIOError:
                return self.received


def heartbeat(system_id: int = 255) -> bytes:
    mav = mavlink2.MAVLink(None, srcSystem=system_id, srcComponent=190)
    return mav.heartbeat_encode(6, 8, 0, 0, 4).pack(mav)


def test_udpin_replies_only_to_verified_peers_at_most_n_and_forgets_silent_ones(tmp_path):
    port = free_udp_port()
    link = open_link(f"udpin:127.0.0.1:{port}")
    clock, _, bridge = make_bridge(tmp_path, [link], {"component_id = 191": "component_id = 191\nudp_max_peers = 3"})
    junk, peers = Raw(), [Raw() for _ in range(5)]
    for _ in range(10):                                   # one junk byte, and a cut frame, per second
        junk.send(b"\x00", port)
        junk.send(heartbeat()[:-3], port)
        for p in peers:
            p.send(heartbeat(), port)
        drive(bridge, clock, 1.0, pump_every_s=0.05)
    time.sleep(0.05)
    assert junk.drain() == 0 and link.stats.refused_datagrams >= 20   # amplification: nothing back
    served = [p.drain() > 0 for p in peers]
    assert served == [True, True, True, False, False] and link.stats.refused_peers > 0
    for _ in range(round(PEER_TIMEOUT_US / 1e6) + 1):   # two keep talking, the third goes silent
        for p in peers[:2]:
            p.send(heartbeat(), port)
        drive(bridge, clock, 1.0, pump_every_s=0.05)
    peers[3].send(heartbeat(), port)
    drive(bridge, clock, 0.5, pump_every_s=0.05)
    assert len(link.peers) == 3 and link.peers.known(peers[3].sock.getsockname())
    assert not link.peers.known(peers[2].sock.getsockname())
    link.close()


def test_gps_port_writes_never_wait_either():
    from mavnav.drivers import nmea
    from mavnav.drivers.linux import serial_opener
    master, slave, path = undrained_pty()
    port = serial_opener(path)(9600)
    command = nmea.pmtk_baud(115200)
    with deadline(5.0, "PMTK commands to a GPS UART nobody reads"):
        for _ in range(5000):
            port.write(command)
    assert port.stats.dropped_writes > 0 and port.stats.queued_bytes <= 4096
    port.close()
    os.close(master)
    os.close(slave)
