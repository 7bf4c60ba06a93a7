"""What we know of the flight controller (our system, component 1), from its own messages.

- Alive: a HEARTBEAT within ``timeout_us`` (3 s, three missed beats). A HEARTBEAT after a
  silence counts as a new session (``sessions``): the autopilot rebooted or its link came back,
  and whatever we told it (our origin) must be told again.
- Home: it has one once it has sent HOME_POSITION; its origin is its last GPS_GLOBAL_ORIGIN.
- Fusion of our ODOMETRY, from its own estimator report:
  PX4's ESTIMATOR_STATUS (230): relative horizontal position (ESTIMATOR_POS_HORIZ_REL) without
  "constant position mode" means vision is fused (PX4 1.16 gains the flag about 2 s after our
  first ODOMETRY, with GPS off).
  ArduPilot's EKF_STATUS_REPORT (193, ardupilotmega dialect, so an unknown frame to our common
  codec and read from its payload): EKF_POS_HORIZ_REL with EKF_VELOCITY_HORIZ and not
  EKF_UNINITIALIZED. With the recipe's EK3_SRC1_POSXY = 6 (ExternalNav) only our ODOMETRY can
  set them; with the autopilot's own GPS as well these flags say nothing about us. Its texts say
  it too: "EKF3 IMU0 is using external nav data" (fused), "PreArm: VisOdom: not healthy" (not).
  At default stream rates a companion port gets no EKF_STATUS_REPORT, so the bridge asks for it
  at 1 Hz once per session (:meth:`AutopilotView.stream_requests`).
"""

from __future__ import annotations

import struct

from pymavlink.dialects.v20 import common as mavlink2

from mavnav.bridge.routing import frame_source

TIMEOUT_US = 3_000_000
EKF_STATUS_REPORT_ID = 193
EKF_VELOCITY_HORIZ, EKF_POS_HORIZ_REL, EKF_UNINITIALIZED = 0x02, 0x08, 0x400
AUTOPILOT_COMPONENT = mavlink2.MAV_COMP_ID_AUTOPILOT1


def ekf_status_flags(msg) -> int | None:
    """``flags`` of an EKF_STATUS_REPORT frame that our common dialect does not know (5 floats, then uint16)."""
    buf = bytes(msg.get_msgbuf())
    if len(buf) < 12 or buf[0] != mavlink2.PROTOCOL_MARKER_V2:
        return None
    payload = buf[10:10 + buf[1]] + bytes(22)         # trailing zeros are trimmed on the wire
    return struct.unpack_from("<H", payload, 20)[0]


def px4_fuses(flags: int) -> bool:
    return bool(flags & mavlink2.ESTIMATOR_POS_HORIZ_REL) and not flags & mavlink2.ESTIMATOR_CONST_POS_MODE


def ardupilot_fuses(flags: int) -> bool:
    return bool(flags & EKF_POS_HORIZ_REL and flags & EKF_VELOCITY_HORIZ) and not flags & EKF_UNINITIALIZED


class AutopilotView:
    def __init__(self, system_id: int, timeout_us: int = TIMEOUT_US) -> None:
        self.system_id = system_id
        self.component_id = AUTOPILOT_COMPONENT
        self._timeout_us = timeout_us
        self.last_heartbeat_us: int | None = None
        self.sessions = 0
        self.autopilot_type: int | None = None
        self.has_home = False
        self.origin: tuple[int, int, int] | None = None     # lat, lon degE7, alt mm (its GPS_GLOBAL_ORIGIN)
        self.fused: bool | None = None                      # None until it has said
        self._requested_session = 0

    def is_autopilot(self, msg) -> bool:
        return frame_source(msg) == (self.system_id, AUTOPILOT_COMPONENT)

    def alive(self, now_us: int) -> bool:
        return self.last_heartbeat_us is not None and now_us - self.last_heartbeat_us <= self._timeout_us

    def on_message(self, msg, now_us: int) -> None:
        """Look at one message from anyone; only the autopilot's own are used."""
        if not self.is_autopilot(msg):
            return
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            if not self.alive(now_us):
                self.sessions += 1
                self.has_home = False
                self.origin = None
                self.fused = None
            self.last_heartbeat_us = now_us
            self.autopilot_type = msg.autopilot
        elif kind == "HOME_POSITION":
            self.has_home = True
        elif kind == "GPS_GLOBAL_ORIGIN":
            self.origin = (msg.latitude, msg.longitude, msg.altitude)
        elif kind == "ESTIMATOR_STATUS":
            self.fused = px4_fuses(msg.flags)
        elif kind == "STATUSTEXT":
            text = msg.text if isinstance(msg.text, str) else msg.text.decode("ascii", "replace")
            if "is using external nav data" in text:
                self.fused = True
            elif "VisOdom: not healthy" in text:
                self.fused = False
        elif kind == f"UNKNOWN_{EKF_STATUS_REPORT_ID}":
            flags = ekf_status_flags(msg)
            if flags is not None:
                self.fused = ardupilot_fuses(flags)

    def stream_requests(self, now_us: int) -> list:
        """Once per session of an ArduPilot: MAV_CMD_SET_MESSAGE_INTERVAL for EKF_STATUS_REPORT at 1 Hz."""
        if (not self.alive(now_us) or self.autopilot_type != mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA
                or self._requested_session == self.sessions):
            return []
        self._requested_session = self.sessions
        return [mavlink2.MAVLink_command_long_message(self.system_id, self.component_id,
                                                      mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                                      EKF_STATUS_REPORT_ID, 1_000_000, 0, 0, 0, 0, 0)]

    def fusion_text(self, now_us: int) -> str:
        if not self.alive(now_us):
            return "autopilot -"
        return {None: "autopilot ?", True: "fused", False: "not fused"}[self.fused]
