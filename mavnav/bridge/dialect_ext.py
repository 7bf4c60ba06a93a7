"""Two messages that today's MAVLink has and pymavlink's bundled common dialect lacks.

- TIMESYNC (111) with its MAVLink 2 extension fields ``target_system``/``target_component``: a
  reply names the requester, so PX4 does not forward every reply to its GCS links. The extension
  leaves the CRC extra (34) unchanged and a receiver with the older dialect ignores the two bytes.
- PROTOCOL_VERSION (300, minimal.xml), the answer to MAV_CMD_REQUEST_MESSAGE(300): CRC extra 217,
  as mavgen computes it from the field list (``tests/mavnav/bridge/test_commands.py`` checks it).

Both are pymavlink message objects (``pack(mav)``), so the codec frames and signs them as usual.
"""

from __future__ import annotations

import struct

from pymavlink.dialects.v20 import common as mavlink2

PROTOCOL_VERSION_ID = 300
PROTOCOL_VERSION_CRC_EXTRA = 217


class TimesyncMessage(mavlink2.MAVLink_timesync_message):
    """TIMESYNC with the extension fields (zeros are trimmed by MAVLink 2, as the spec allows)."""

    fieldnames = ["tc1", "ts1", "target_system", "target_component"]
    ordered_fieldnames = fieldnames
    fieldtypes = ["int64_t", "int64_t", "uint8_t", "uint8_t"]
    _packer = struct.Struct("<qqBB")

    def __init__(self, tc1: int, ts1: int, target_system: int = 0, target_component: int = 0) -> None:
        super().__init__(tc1, ts1)
        self.target_system = target_system
        self.target_component = target_component

    def pack(self, mav, force_mavlink1: bool = False) -> bytes:
        payload = self._packer.pack(self.tc1, self.ts1, self.target_system, self.target_component)
        return self._pack(mav, self.crc_extra, payload, force_mavlink1=force_mavlink1)


def timesync_target(msg) -> tuple[int, int]:
    """The extension target of a received TIMESYNC from its frame ((0, 0) when trimmed or absent)."""
    buf = bytes(msg.get_msgbuf())
    if len(buf) < 10 or buf[0] != mavlink2.PROTOCOL_MARKER_V2:
        return 0, 0
    payload = buf[10:10 + buf[1]] + bytes(18)      # MAVLink 2 trims trailing zeros: pad them back
    return payload[16], payload[17]


class ProtocolVersionMessage(mavlink2.MAVLink_message):
    """PROTOCOL_VERSION: version ×100 (MAVLink 2 = 200), min/max, spec and library hashes (8 bytes each)."""

    id = PROTOCOL_VERSION_ID
    msgname = "PROTOCOL_VERSION"
    fieldnames = ["version", "min_version", "max_version", "spec_version_hash", "library_version_hash"]
    ordered_fieldnames = fieldnames
    fieldtypes = ["uint16_t", "uint16_t", "uint16_t", "uint8_t", "uint8_t"]
    crc_extra = PROTOCOL_VERSION_CRC_EXTRA
    _packer = struct.Struct("<HHH8s8s")

    def __init__(self, version: int, min_version: int, max_version: int, spec_version_hash: bytes = bytes(8),
                 library_version_hash: bytes = bytes(8)) -> None:
        super().__init__(PROTOCOL_VERSION_ID, "PROTOCOL_VERSION")
        self._fieldnames = self.fieldnames
        self.version, self.min_version, self.max_version = version, min_version, max_version
        self.spec_version_hash, self.library_version_hash = spec_version_hash, library_version_hash

    def pack(self, mav, force_mavlink1: bool = False) -> bytes:
        payload = self._packer.pack(self.version, self.min_version, self.max_version, self.spec_version_hash,
                                    self.library_version_hash)
        return self._pack(mav, self.crc_extra, payload, force_mavlink1=force_mavlink1)
