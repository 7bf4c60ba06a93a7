"""A parameter download through a forwarder that passes one message per 4 ms loses nothing.

PX4 forwards a GCS's traffic for us through a small buffer; when our list left in one burst it
dropped 4 of 18 values. The forwarder here is that: a queue of ``CAPACITY`` frames, drained one
frame per 4 ms of simulated time, dropping what arrives while it is full. Everything the bridge
sends (ODOMETRY, ATTITUDE_QUATERNION, DISTANCE_SENSOR, HEARTBEAT, ...) shares it with the list.
"""

import socket
from collections import deque

from mavnav.bridge.links import UdpLink, parse_url
from mavnav.estimator.params import param_schema
from tests.mavnav.bridge.harness import Peer, drive, free_udp_port, make_bridge

COUNT = len(param_schema()) + 2
CAPACITY = 8
DRAIN_US = 4_000


class Forwarder:
    def __init__(self, gcs_port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.gcs = ("127.0.0.1", gcs_port)
        self.bridge_address = None
        self.queue: deque[bytes] = deque()
        self.dropped = 0
        self._next_us = 0

    @property
    def port(self) -> int:
        return self.sock.getsockname()[1]

    def step(self, t_us: int) -> None:
        while True:
            try:
                data, peer = self.sock.recvfrom(65536)
            except BlockingIOError:
                break
            if peer == self.gcs:
                if self.bridge_address is not None:
                    self.sock.sendto(data, self.bridge_address)     # the GCS's requests go straight on
                continue
            self.bridge_address = peer
            if len(self.queue) >= CAPACITY:
                self.dropped += 1
            else:
                self.queue.append(data)
        if self.queue and t_us >= self._next_us:
            self.sock.sendto(self.queue.popleft(), self.gcs)
            self._next_us = t_us + DRAIN_US


def test_a_list_download_through_a_slow_forwarder_loses_nothing(tmp_path):
    gcs_port = free_udp_port()
    gcs = Peer(f"udpin:127.0.0.1:{gcs_port}")
    forwarder = Forwarder(gcs_port)
    link = UdpLink(parse_url(f"udpout:127.0.0.1:{forwarder.port}"))
    clock, _, bridge = make_bridge(tmp_path, [link])
    try:
        drive(bridge, clock, 1.5, peers=[gcs], pump_every_s=0.001, on_pump=forwarder.step)
        gcs.received.clear()
        dropped_before = forwarder.dropped
        for _ in range(2):              # two GCS asking at once, as QGroundControl and MAVProxy would
            gcs.mav.param_request_list_send(1, 191)
        drive(bridge, clock, 1.5, peers=[gcs], pump_every_s=0.001, on_pump=forwarder.step)
        gcs.drain(0.2)
        values = [m for m in gcs.of("PARAM_VALUE") if m.get_srcComponent() == 191]
        assert sorted({v.param_index for v in values}) == list(range(COUNT))
        assert forwarder.dropped == dropped_before, "the forwarder overflowed"
        assert len(gcs.of("ODOMETRY")) > 30            # the streams went through it too
    finally:
        gcs.close()
        link.close()
        forwarder.sock.close()
