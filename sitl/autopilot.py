"""A fake autopilot on the far end of the bridge's serial link (a real pty pair).

It plays ArduCopter 4.7 or PX4 1.16 on their companion link (``sitl/autopilot_profiles.py``):
their HEARTBEAT and streams, their TIMESYNC requests and STATUSTEXT, its own parameter list
(PARAM_REQUEST_LIST/READ/SET for component 1), COMMAND_ACKs, SET_GPS_GLOBAL_ORIGIN and
SET_HOME_POSITION; and it decides, by the real one's rules, whether it would fuse our ODOMETRY,
which it reports in EKF_STATUS_REPORT (ArduPilot) or ESTIMATOR_STATUS (PX4) like the real one,
so ``mavnav sitl`` shows "fused" or "not fused". A wrong frame is silently not fused.

It records every message it receives with the time it arrived (``keep``), and can send
PARAM_SET on behalf of a ground station, or reboot (silent for a few seconds, then fresh).
"""

from __future__ import annotations

import math
import os
import pty
import struct
import tty
from collections import deque

from pymavlink.dialects.v20 import ardupilotmega as apm

from mavnav.sitl.autopilot_profiles import EKF_FUSED, EKF_NOT_FUSED, EST_FUSED, EST_NOT_FUSED, Profile, profile
from mavnav.sitl.autopilot_streams import raw_frame, stream_message

PARAMS_PER_PUMP = 4              # 800 values/s at the 5 ms pump, as fast as a real one sends its list
STAT_RUNTIME_PERIOD_US = 30_000_000
PREARM_PERIOD_US = 30_000_000


def _bits_to_float(value: int) -> float:
    return struct.unpack("<f", struct.pack("<i", int(value)))[0]


def _float_to_bits(value: float) -> int:
    return struct.unpack("<i", struct.pack("<f", value))[0]


class FakeAutopilot:
    def __init__(self, clock, profile_name: str = "ardupilot", system_id: int = 1, component_id: int = 1,
                 keep: bool = True) -> None:
        self.clock = clock
        self.profile: Profile = profile(profile_name)
        master, slave = pty.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        self._master = master
        self._slave_fd = slave           # kept open so the pty lives until close()
        self.device = os.ttyname(slave)
        self.system_id, self.component_id = system_id, component_id
        self.mav = apm.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        self.received: list[tuple[int, object]] = []     # (arrival µs, message), when ``keep``
        self.keep = keep
        self.counts: dict[str, int] = {}
        self.bad_frames = 0
        self.timesync_replies: list[tuple[int, int]] = []  # (our ts1 sent, their tc1)
        self.texts_sent: list[str] = []
        self.params = dict(self.profile.params)
        self._names = list(self.params)
        self._boot(clock.now_us())

    def _boot(self, now_us: int) -> None:
        self.boot_us = now_us
        self._down_until_us = 0
        self._next: dict = {}
        self._param_queue: deque[int] = deque()
        self._texts_due = list(self.profile.boot_texts)
        self.origin: tuple[int, int, int] | None = None
        self.home = False
        self.home_at: tuple[int, int, int] | None = None
        self.fused = False
        self._good_since_us: int | None = None
        self._last_odometry_us: int | None = None
        self._last_good_us: int | None = None
        self._refused_estimator: set[int] = set()

    # -- plumbing ---------------------------------------------------------------------------------
    @property
    def url(self) -> str:
        return f"serial:{self.device}:921600"

    def attach(self, loop) -> None:
        loop.every(5_000, self.pump, priority=4)

    def _write(self, msg) -> None:
        data = msg if isinstance(msg, bytes | bytearray) else msg.pack(self.mav)
        try:
            os.write(self._master, data)
        except OSError:
            pass

    def _text(self, severity: int, text: str) -> None:
        self.texts_sent.append(text)
        self._write(apm.MAVLink_statustext_message(severity, text.encode()[:50], 0, 0))

    def _every(self, key, period_us: float, now_us: int) -> bool:
        due = self._next.get(key, 0)
        if now_us < due:
            return False
        self._next[key] = max(due + period_us, now_us) if due else now_us + period_us
        return True

    # -- the loop ---------------------------------------------------------------------------------
    def pump(self) -> None:
        now = self.clock.now_us()
        data = self._read()
        if now < self._down_until_us:
            return                                   # rebooting: deaf and mute
        if self._down_until_us:
            self._boot(now)
        for msg in self.mav.parse_buffer(data) or []:
            self._receive(msg, now)
        self._update_fusion(now)
        self._send_streams(now)
        for _ in range(PARAMS_PER_PUMP):
            if self._param_queue:
                self._write(self._param_value(self._param_queue.popleft()))

    def _read(self) -> bytes:
        chunks = []
        while True:
            try:
                data = os.read(self._master, 65536)
            except (BlockingIOError, OSError):
                break
            if not data:
                break
            chunks.append(data)
        return b"".join(chunks)

    def _send_streams(self, now: int) -> None:
        p = self.profile
        for kind, rate in p.streams.items():
            if kind == "HOME_POSITION" and not self.home:
                continue
            if self._every(kind, 1e6 / rate, now):
                self._write(stream_message(kind, now, self))
        for msg_id, rate in p.raw_streams.items():
            if self._every(msg_id, 1e6 / rate, now):
                self._write(raw_frame(msg_id, self.mav))
        if self._every("timesync", p.timesync_period_us, now):
            self._write(apm.MAVLink_timesync_message(0, now * 1000))
        while self._texts_due and now - self.boot_us >= self._texts_due[0][0] * 1e6:
            _, severity, text = self._texts_due.pop(0)
            self._text(severity, text)
        if p.name == "ardupilot":
            if self._every("stat_runtime", STAT_RUNTIME_PERIOD_US, now + STAT_RUNTIME_PERIOD_US // 2):
                self._write(self._param_value(self._names.index("STAT_RUNTIME"), 65535))
            if not self.fused and self._every("prearm", PREARM_PERIOD_US, now):
                self._text(apm.MAV_SEVERITY_CRITICAL, p.not_fused_text)

    # -- fusion -----------------------------------------------------------------------------------
    def _on_odometry(self, msg, now: int) -> None:
        p = self.profile
        if self._last_odometry_us is not None and now - self._last_odometry_us < p.min_interval_us:
            return                                   # ArduPilot drops ODOMETRY faster than 50 Hz
        self._last_odometry_us = now
        if msg.estimator_type not in p.accepted_estimators:
            if msg.estimator_type not in self._refused_estimator:
                self._refused_estimator.add(msg.estimator_type)
                self._text(apm.MAV_SEVERITY_ERROR, f"ODOMETRY: estimator_type {msg.estimator_type} unsupported")
            return
        good = (msg.frame_id in p.accepted_frames and msg.child_frame_id == apm.MAV_FRAME_BODY_FRD
                and p.quality_ok(msg.quality, self.params) and p.fuses_config(self.params)
                and all(math.isfinite(v) for v in (msg.x, msg.y, msg.z, *msg.q))
                and abs(math.sqrt(sum(v * v for v in msg.q)) - 1.0) < 1e-3)
        if good:
            self._last_good_us = now
            if self._good_since_us is None:
                self._good_since_us = now

    def _update_fusion(self, now: int) -> None:
        p = self.profile
        if self._last_good_us is None or now - self._last_good_us > p.vision_timeout_us:
            self._good_since_us = None
            self.fused = False
            return
        fused = now - self._good_since_us >= p.fuse_after_us
        if fused and not self.fused:
            for text in p.fused_texts:
                self._text(apm.MAV_SEVERITY_INFO, text)
        self.fused = fused

    def ekf_flags(self) -> int:
        if self.profile.name == "ardupilot":
            return EKF_FUSED if self.fused else EKF_NOT_FUSED
        return EST_FUSED if self.fused else EST_NOT_FUSED

    # -- what others send -------------------------------------------------------------------------
    def _for_me(self, msg) -> bool:
        names = msg.get_fieldnames()
        if "target_system" not in names:
            return True
        component = msg.target_component if "target_component" in names else 0
        return msg.target_system in (0, self.system_id) and component in (0, self.component_id)

    def _receive(self, msg, now: int) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            self.bad_frames += 1
            return
        self.counts[kind] = self.counts.get(kind, 0) + 1
        if self.keep:
            self.received.append((now, msg))
        if kind == "ODOMETRY" and msg.get_srcComponent() != self.component_id:
            self._on_odometry(msg, now)
        elif kind == "TIMESYNC":
            if msg.tc1 != 0:
                if self.keep:
                    self.timesync_replies.append((msg.ts1, msg.tc1))
            else:
                self._write(apm.MAVLink_timesync_message(now * 1000, msg.ts1))
        elif kind.startswith("UNKNOWN") or not self._for_me(msg):
            return
        elif kind == "PARAM_REQUEST_LIST":
            self._param_queue.extend(i for i in range(len(self._names)) if i not in self._param_queue)
        elif kind == "PARAM_REQUEST_READ":
            name = msg.param_id
            index = self._names.index(name) if msg.param_index < 0 and name in self.params else msg.param_index
            if 0 <= index < len(self._names):
                self._write(self._param_value(index))
        elif kind == "PARAM_SET":
            self._param_set(msg)
        elif kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._command(msg, now)
        elif kind == "SET_GPS_GLOBAL_ORIGIN":
            if self.origin is None or self.profile.name == "px4":   # ArduPilot keeps the first origin
                self.origin = (msg.latitude, msg.longitude, msg.altitude)
                if self.profile.name == "ardupilot":
                    self._text(apm.MAV_SEVERITY_INFO, "EKF3 IMU0 origin set")
            self._write(self._origin_message(now))
        elif kind == "SET_HOME_POSITION":
            self.home = True
            self.home_at = (msg.latitude, msg.longitude, msg.altitude)
            self._write(stream_message("HOME_POSITION", now, self))

    def _origin_message(self, now: int):
        lat, lon, alt = self.origin or (0, 0, 0)
        return apm.MAVLink_gps_global_origin_message(lat, lon, alt, now)

    def _param_value(self, index: int, shown_index: int | None = None):
        """PARAM_VALUE of one parameter (``shown_index`` 65535: an unsolicited change, as ArduPilot sends)."""
        name = self._names[index]
        value, ptype = self.params[name]
        if self.profile.param_bytewise and ptype != apm.MAV_PARAM_TYPE_REAL32:
            encoded = _bits_to_float(value)
        else:
            encoded = float(value)
        return apm.MAVLink_param_value_message(name.encode(), encoded, ptype, len(self._names),
                                               index if shown_index is None else shown_index)

    def _param_set(self, msg) -> None:
        name = msg.param_id
        if name not in self.params:
            return
        _, ptype = self.params[name]
        if ptype == apm.MAV_PARAM_TYPE_REAL32:
            value = float(msg.param_value)
        elif self.profile.param_bytewise:
            value = _float_to_bits(msg.param_value)
        else:
            value = round(msg.param_value)
        self.params[name] = (value, ptype)
        self._write(self._param_value(self._names.index(name)))

    def _command(self, msg, now: int) -> None:
        replies = []
        result = apm.MAV_RESULT_ACCEPTED
        if msg.command == apm.MAV_CMD_REQUEST_MESSAGE:
            wanted = round(msg.param1) if math.isfinite(msg.param1) else -1
            if wanted == apm.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
                replies.append(apm.MAVLink_autopilot_version_message(
                    self.profile.capabilities, self.profile.flight_sw_version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
                    0, 0, 0, [0] * 18))
            elif wanted == apm.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN and self.origin is not None:
                replies.append(self._origin_message(now))
            elif wanted == apm.MAVLINK_MSG_ID_HOME_POSITION and self.home:
                replies.append(stream_message("HOME_POSITION", now, self))
            else:
                result = apm.MAV_RESULT_FAILED if wanted in (49, 242) else apm.MAV_RESULT_UNSUPPORTED
        elif msg.command == apm.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN and round(msg.param1) == 1:
            self._write(apm.MAVLink_command_ack_message(msg.command, result, 0, 0, msg.get_srcSystem(),
                                                        msg.get_srcComponent()))
            self.reboot()
            return
        elif msg.command not in (apm.MAV_CMD_COMPONENT_ARM_DISARM, apm.MAV_CMD_SET_MESSAGE_INTERVAL):
            result = apm.MAV_RESULT_UNSUPPORTED
        self._write(apm.MAVLink_command_ack_message(msg.command, result, 0, 0, msg.get_srcSystem(),
                                                    msg.get_srcComponent()))
        for reply in replies:
            self._write(reply)

    # -- for tests and the runner -----------------------------------------------------------------
    def reboot(self, down_s: float = 4.0) -> None:
        """Go silent for ``down_s`` (longer than three missed heartbeats), then start afresh."""
        self._down_until_us = self.clock.now_us() + round(down_s * 1e6)

    def send_param_set(self, name: str, value: float, target_component: int = 191) -> None:
        self._write(apm.MAVLink_param_set_message(1, target_component, name.encode(), value,
                                                  apm.MAV_PARAM_TYPE_REAL32))

    def of(self, kind: str) -> list:
        return [m for _, m in self.received if m.get_type() == kind]

    def close(self) -> None:
        for fd in (self._master, self._slave_fd):
            try:
                os.close(fd)
            except OSError:
                pass
