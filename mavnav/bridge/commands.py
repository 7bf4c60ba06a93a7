"""The MAVLink command protocol for our component, and the MAVLink FTP refusal.

COMMAND_LONG and COMMAND_INT addressed to our component always get one COMMAND_ACK (to the
sender), sent before whatever the command produces:

- MAV_CMD_REQUEST_MESSAGE (512): AUTOPILOT_VERSION (148) with our version and capabilities
  MAVLINK2 + PARAM_FLOAT, PROTOCOL_VERSION (300: MAVLink 2.0), HEARTBEAT (0) and SYS_STATUS (1);
  any other id is DENIED. The older MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES (520) and
  MAV_CMD_REQUEST_PROTOCOL_VERSION (519) do the same for their message.
- MAV_CMD_SET_MESSAGE_INTERVAL (511) for our streams (ODOMETRY, ATTITUDE_QUATERNION, HIGHRES_IMU):
  param2 µs, −1 off, 0 the configured default; out of the stream's bounds or another id is DENIED.
  Like an autopilot's stream rates it lasts until restart (NAV_ODOM_HZ/NAV_ATT_HZ persist).
- MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN (246): param2 (the companion's action) 1 restarts the filter
  after the ACK has gone; 0 asks nothing of us (ACCEPTED); shutdown/bootloader are UNSUPPORTED.
- Everything else: UNSUPPORTED.

A command to component 0 (every component of our system) is acked only when we carried it out
(ACCEPTED): an unsupported one, or a REQUEST_MESSAGE / SET_MESSAGE_INTERVAL for a message that is
not ours, gets no ACK, so we never contradict the autopilot's own answer to, say, an arming
command or MAVProxy's `messageinterval ATTITUDE` (both sent to 1/0).

MAVLink FTP to our component gets an immediate NAK: we have no file system to offer, and
MAVProxy's and QGroundControl's parameter download then fall back to PARAM_REQUEST_LIST at once
instead of waiting out their FTP timeouts.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink2

from mavnav.bridge.dialect_ext import PROTOCOL_VERSION_ID, ProtocolVersionMessage

CAPABILITIES = mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
SUPPORTED = frozenset({mavlink2.MAV_CMD_REQUEST_MESSAGE, mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
                       mavlink2.MAV_CMD_REQUEST_PROTOCOL_VERSION, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL,
                       mavlink2.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN})
MAVLINK_VERSION = 200          # PROTOCOL_VERSION's ×100 encoding: MAVLink 2.0
FTP_NAK = 129                  # kRspNak
FTP_OPEN_FILE_RO, FTP_LIST_DIRECTORY = 4, 3
FTP_ERR_UNKNOWN_COMMAND, FTP_ERR_FILE_NOT_FOUND = 7, 10
_VERSION_TYPES = {"dev": mavlink2.FIRMWARE_VERSION_TYPE_DEV, "a": mavlink2.FIRMWARE_VERSION_TYPE_ALPHA,
                  "b": mavlink2.FIRMWARE_VERSION_TYPE_BETA, "rc": mavlink2.FIRMWARE_VERSION_TYPE_RC}


def encode_version(version: str) -> int:
    """``"1.2.3"`` → MAVLink's ``major << 24 | minor << 16 | patch << 8 | type`` (OFFICIAL = 255).

    A pre-release (``0.3.0rc1``, ``0.3.0.dev2``, ``0.3.0b1``) carries its type (RC, DEV, BETA...).
    """
    match = re.match(r"(\d+)(?:\.(\d+))?(?:\.(\d+))?\.?(dev|a|b|rc)?", version)
    if match is None:
        raise ValueError(f"version {version!r}: expected MAJOR.MINOR.PATCH")
    major, minor, patch = (min(255, int(g or 0)) for g in match.groups()[:3])
    kind = _VERSION_TYPES.get(match.group(4) or "", mavlink2.FIRMWARE_VERSION_TYPE_OFFICIAL)
    return major << 24 | minor << 16 | patch << 8 | kind


@dataclass(frozen=True)
class Outcome:
    """What a command produced: replies (the ACK first) and what to do once they are sent."""

    replies: list = field(default_factory=list)
    after: Callable[[], None] | None = None


class CommandServer:
    """Answers commands for one component.

    Parameters
    ----------
    version : our software version (``mavnav.__version__``)
    set_interval : ``(message_id, interval_us) → bool``; −1 off, 0 default; False refuses
    restart : restarts the filter (called after the ACK went out)
    message : ``message_id → message`` for HEARTBEAT/SYS_STATUS on request, or None
    """

    def __init__(self, system_id: int, component_id: int, version: str,
                 set_interval: Callable[[int, float], bool], restart: Callable[[], None],
                 message: Callable[[int], object | None] = lambda _id: None) -> None:
        self.system_id, self.component_id = system_id, component_id
        self._version = encode_version(version)
        self._set_interval, self._restart, self._message = set_interval, restart, message
        self.acks: dict[int, int] = {}           # command → last result (for status and tests)

    def handle(self, msg) -> Outcome:
        explicit = msg.target_component == self.component_id
        command = msg.command
        if command in SUPPORTED and not (math.isfinite(msg.param1) and math.isfinite(msg.param2)):
            result, replies, after = mavlink2.MAV_RESULT_DENIED, [], None    # NaN where we need a number
        else:
            result, replies, after = self._run(command, msg)
        if result != mavlink2.MAV_RESULT_ACCEPTED and not explicit:
            return Outcome()             # to every component: a refusal is the autopilot's to say
        self.acks[command] = result
        ack = mavlink2.MAVLink_command_ack_message(command, result, 0, 0, msg.get_srcSystem(),
                                                  msg.get_srcComponent())
        return Outcome([ack, *replies], after)

    def _run(self, command: int, msg) -> tuple[int, list, Callable[[], None] | None]:
        accepted, denied = mavlink2.MAV_RESULT_ACCEPTED, mavlink2.MAV_RESULT_DENIED
        if command == mavlink2.MAV_CMD_REQUEST_MESSAGE:
            reply = self.requested(round(msg.param1))
            return (accepted, [reply], None) if reply is not None else (denied, [], None)
        if command == mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            return accepted, [self.autopilot_version()], None
        if command == mavlink2.MAV_CMD_REQUEST_PROTOCOL_VERSION:
            return accepted, [self.protocol_version()], None
        if command == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL:
            ok = self._set_interval(round(msg.param1), float(msg.param2))
            return (accepted if ok else denied), [], None
        if command == mavlink2.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN:
            companion = round(msg.param2)
            if companion == 1:
                return accepted, [], self._restart
            if companion == 0:
                return accepted, [], None
        return mavlink2.MAV_RESULT_UNSUPPORTED, [], None

    def requested(self, message_id: int):
        if message_id == mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return self.autopilot_version()
        if message_id == PROTOCOL_VERSION_ID:
            return self.protocol_version()
        return self._message(message_id)

    def autopilot_version(self):
        return mavlink2.MAVLink_autopilot_version_message(CAPABILITIES, self._version, 0, 0, 0, bytes(8), bytes(8),
                                                          bytes(8), 0, 0, 0, bytes(18))

    @staticmethod
    def protocol_version():
        return ProtocolVersionMessage(MAVLINK_VERSION, MAVLINK_VERSION, MAVLINK_VERSION)


def ftp_nak(msg):
    """The NAK for one FILE_TRANSFER_PROTOCOL request: same session, seq + 1, the request's opcode."""
    request = bytes(msg.payload) + bytes(12)
    seq = (request[0] | request[1] << 8) + 1
    opcode = request[3]
    error = FTP_ERR_FILE_NOT_FOUND if opcode in (FTP_OPEN_FILE_RO, FTP_LIST_DIRECTORY) else FTP_ERR_UNKNOWN_COMMAND
    header = bytes([seq & 0xFF, (seq >> 8) & 0xFF, request[2], FTP_NAK, 1, opcode, 0, 0, 0, 0, 0, 0])
    payload = (header + bytes([error])).ljust(251, b"\0")
    return mavlink2.MAVLink_file_transfer_protocol_message(0, msg.get_srcSystem(), msg.get_srcComponent(), payload)
