"""Replays the shared autopilot captures (../shared/data/autopilot/*.tlog) into a live bridge.

The companion-link capture is sent, at its own pace, from a UDP socket standing where the
autopilot would be; the GCS-link capture from a socket standing where the ground station would
be. Both sockets keep every frame the bridge sends them (raw bytes, so forwarding can be
checked byte for byte). The bridge is driven by synthetic sensors at rest meanwhile.
"""

from __future__ import annotations

import socket
from dataclasses import dataclass, field
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink2

from mavnav.bridge.links import UdpLink, parse_url
from mavnav.logs.tlog import read_tlog
from tests.mavnav.bridge.harness import drive, make_bridge

AUTOPILOTS = ("arducopter-4.7", "px4-1.16")


def capture(shared_data: Path, autopilot: str, link: str) -> list[tuple[int, bytes, object]]:
    """(µs since the first frame, raw frame, message) for every frame of one capture."""
    rows = [(t, bytes(m.get_msgbuf()), m) for t, m in read_tlog(shared_data / "autopilot" / f"{autopilot}-{link}.tlog")]
    t0 = rows[0][0]
    return [(t - t0, raw, m) for t, raw, m in rows]


def targets(msg) -> tuple[int, int] | None:
    """(target_system, target_component) of a message that has them (component 0 when absent)."""
    names = msg.get_fieldnames() if msg.get_type() != "UNKNOWN" and not msg.get_type().startswith("UNKNOWN_") else []
    if "target_system" not in names:
        return None
    return msg.target_system, getattr(msg, "target_component", 0)


@dataclass
class Endpoint:
    """A UDP socket playing the autopilot or the GCS: sends captured frames, keeps what arrives."""

    frames: list[tuple[int, bytes, object]]
    sock: socket.socket = field(default_factory=lambda: socket.socket(socket.AF_INET, socket.SOCK_DGRAM))
    sent: int = 0
    raw_in: list[bytes] = field(default_factory=list)
    messages: list = field(default_factory=list)

    def __post_init__(self) -> None:
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self._parser = mavlink2.MAVLink(None)
        self._parser.robust_parsing = True

    @property
    def url(self) -> str:
        return f"udpout:127.0.0.1:{self.sock.getsockname()[1]}"

    def send_due(self, elapsed_us: int, bridge_address) -> None:
        while self.sent < len(self.frames) and self.frames[self.sent][0] <= elapsed_us:
            self.sock.sendto(self.frames[self.sent][1], bridge_address)
            self.sent += 1

    def collect(self) -> None:
        while True:
            try:
                data = self.sock.recv(65536)
            except BlockingIOError:
                return
            for msg in self._parser.parse_buffer(data) or []:
                if msg.get_type() != "BAD_DATA":
                    self.raw_in.append(bytes(msg.get_msgbuf()))
                    self.messages.append(msg)

    def of(self, kind: str, component: int | None = None) -> list:
        return [m for m in self.messages if m.get_type() == kind
                and (component is None or m.get_srcComponent() == component)]


def replay(tmp_path: Path, shared_data: Path, autopilot: str, gcs_capture: bool = True, until_s: float = 1e9):
    """Run the bridge beside both captures of ``autopilot`` (their first ``until_s`` seconds):
    (bridge, autopilot end, gcs end, seconds)."""
    def window(link):
        return [row for row in capture(shared_data, autopilot, link) if row[0] <= until_s * 1e6]
    ap = Endpoint(window("companion-link"))
    gcs = Endpoint(window("gcs-link") if gcs_capture else [])
    links = [UdpLink(parse_url(ap.url)), UdpLink(parse_url(gcs.url))]
    clock, _, bridge = make_bridge(tmp_path, links)
    seconds = max(ap.frames[-1][0], gcs.frames[-1][0] if gcs.frames else 0) / 1e6 + 2.0
    start_us = clock.now_us()
    try:
        drive(bridge, clock, 0.05)          # a UDP link learns its own address once it has sent

        def pump(t_us: int) -> None:
            for end, link in ((ap, links[0]), (gcs, links[1])):
                end.send_due(t_us - start_us, ("127.0.0.1", link.local_address[1]))
                end.collect()

        drive(bridge, clock, seconds, pump_every_s=0.01, on_pump=pump)
        for end in (ap, gcs):
            end.collect()
    finally:
        for link in links:
            link.close()
        for end in (ap, gcs):
            end.sock.close()
    return bridge, ap, gcs, seconds
