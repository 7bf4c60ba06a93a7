"""A fake autopilot on the far end of the bridge's serial link (a real pty pair).

It behaves like the flight controller's side of a companion link: HEARTBEAT at 1 Hz from
component 1 (so QGroundControl, via the bridge's forwarding, sees a vehicle), TIMESYNC requests
at 10 Hz (as PX4 sends on its onboard link), and it records every message it receives with the
time it arrived. It can send PARAM_SET on behalf of a ground station.
"""

from __future__ import annotations

import os
import pty
import tty

from pymavlink.dialects.v20 import common as mavlink2


class FakeAutopilot:
    def __init__(self, clock, system_id: int = 1, component_id: int = 1, keep: bool = True) -> None:
        self.clock = clock
        master, slave = pty.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        self._master = master
        self._slave_fd = slave           # kept open so the pty lives until close()
        self.device = os.ttyname(slave)
        self.mav = mavlink2.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        self.received: list[tuple[int, object]] = []     # (arrival µs, message), when ``keep``
        self.keep = keep
        self.counts: dict[str, int] = {}
        self.bad_frames = 0
        self._next_heartbeat = 0
        self._next_timesync = 0
        self.timesync_replies: list[tuple[int, int]] = []  # (our ts1 sent, their tc1)

    @property
    def url(self) -> str:
        return f"serial:{self.device}:921600"

    def attach(self, loop) -> None:
        loop.every(5_000, self.pump, priority=4)

    def _write(self, msg) -> None:
        try:
            os.write(self._master, msg.pack(self.mav))
        except OSError:
            pass

    def pump(self) -> None:
        now = self.clock.now_us()
        if now >= self._next_heartbeat:
            self._next_heartbeat = now + 1_000_000
            self._write(mavlink2.MAVLink_heartbeat_message(mavlink2.MAV_TYPE_QUADROTOR,
                                                           mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0,
                                                           mavlink2.MAV_STATE_STANDBY, 3))
        if now >= self._next_timesync:
            self._next_timesync = now + 100_000
            self._write(mavlink2.MAVLink_timesync_message(0, now * 1000))
        while True:
            try:
                data = os.read(self._master, 65536)
            except (BlockingIOError, OSError):
                break
            if not data:
                break
            for msg in self.mav.parse_buffer(data) or []:
                if msg.get_type() == "BAD_DATA":
                    self.bad_frames += 1
                    continue
                kind = msg.get_type()
                self.counts[kind] = self.counts.get(kind, 0) + 1
                if self.keep:
                    self.received.append((now, msg))
                if kind == "TIMESYNC" and msg.tc1 != 0 and self.keep:
                    self.timesync_replies.append((msg.ts1, msg.tc1))

    def send_param_set(self, name: str, value: float, target_component: int = 191) -> None:
        self._write(mavlink2.MAVLink_param_set_message(1, target_component, name.encode(), value,
                                                       mavlink2.MAV_PARAM_TYPE_REAL32))

    def of(self, kind: str) -> list:
        return [m for _, m in self.received if m.get_type() == kind]

    def close(self) -> None:
        for fd in (self._master, self._slave_fd):
            try:
                os.close(fd)
            except OSError:
                pass
