"""MAVLink telemetry logs (.tlog): each frame preceded by its 8-byte big-endian µs timestamp, as
MAVProxy and QGroundControl write them, so MAVExplorer and mavlogdump open ours.

Our timestamps come from the injected clock (monotonic µs), not the wall clock; tools that show
dates will show them near 1970. The writer buffers and flushes at least every ``flush_us`` (a
crash loses at most that much); the reader stops cleanly at a frame cut by a crash.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink2

PREFIX = struct.Struct(">Q")


class TlogWriter:
    def __init__(self, path: str | Path, flush_us: int = 1_000_000) -> None:
        self._file = open(path, "wb")  # noqa: SIM115 - closed by close()
        self._buf = bytearray()
        self._flush_us = flush_us
        self._last_flush_us: int | None = None
        self.frames = 0

    def write(self, t_us: int, frame: bytes) -> None:
        self._buf += PREFIX.pack(max(0, int(t_us)))
        self._buf += frame
        self.frames += 1
        if self._last_flush_us is None:
            self._last_flush_us = t_us
        elif t_us - self._last_flush_us >= self._flush_us or len(self._buf) > (1 << 20):
            self.flush(t_us)

    def flush(self, t_us: int | None = None) -> None:
        if self._buf:
            self._file.write(self._buf)
            self._file.flush()
            self._buf.clear()
        if t_us is not None:
            self._last_flush_us = t_us

    def close(self) -> None:
        self.flush()
        self._file.close()


def read_tlog(path: str | Path, damage: list[str] | None = None) -> Iterator[tuple[int, object]]:
    """(timestamp µs, message) for every whole frame; stops at a truncated or corrupt tail.

    ``damage``: if given, a stop before the end of the file appends one line saying where and how
    much was used (for the tools' ``warning:``)."""
    data = Path(path).read_bytes()
    mav = mavlink2.MAVLink(None)
    mav.robust_parsing = True
    i = frames = 0
    while i + PREFIX.size < len(data):
        (t_us,) = PREFIX.unpack_from(data, i)
        magic = data[i + PREFIX.size]
        j = i + PREFIX.size
        if magic == 0xFD and j + 10 <= len(data):
            length = 12 + data[j + 1] + 13 * (data[j + 2] & 0x01)
        elif magic == 0xFE and j + 6 <= len(data):
            length = 8 + data[j + 1]
        else:
            break
        if j + length > len(data):
            break                           # cut mid-frame
        for msg in mav.parse_buffer(data[j:j + length]) or []:
            if msg.get_type() != "BAD_DATA":
                frames += 1
                yield t_us, msg
        i = j + length
    if damage is not None and i < len(data):
        damage.append(f"{path}: cut or corrupt at byte {i} of {len(data)}: used the {frames} frames before it")


class FastMessage:
    """A decoded sensor message with pymavlink's field names (see :func:`read_sensors`)."""

    __slots__ = ("_type", "_component", "__dict__")

    def __init__(self, kind: str, component: int, fields: dict) -> None:
        self._type = kind
        self._component = component
        self.__dict__.update(fields)

    def get_type(self) -> str:
        return self._type

    def get_srcComponent(self) -> int:  # noqa: N802 - pymavlink's name
        return self._component


def _fast_decoders(kinds) -> dict:
    decoders = {}
    for cls in (mavlink2.MAVLink_highres_imu_message, mavlink2.MAVLink_gps_raw_int_message,
                mavlink2.MAVLink_distance_sensor_message):
        name = cls.msgname
        if name not in kinds:
            continue
        layout = []
        for field_name, length in zip(cls.ordered_fieldnames, cls.array_lengths, strict=True):
            layout.append((field_name, length))
        decoders[cls.id] = (name, cls.unpacker, layout)
    return decoders


def read_sensors(path: str | Path, kinds=("HIGHRES_IMU", "GPS_RAW_INT", "DISTANCE_SENSOR"),
                 others=("NAMED_VALUE_FLOAT",), raw=()) -> Iterator[tuple[int, object]]:
    """Fast reader for replay: the fixed-layout sensor messages are unpacked with ``struct``
    directly (pymavlink's per-byte parser is slower than the filter itself); ``others`` go through
    pymavlink; everything else is skipped. CRCs are not checked on this path (the file is our own
    record or import; :func:`read_tlog` checks them). Stops at a frame cut by a crash.

    ``raw``: kinds (among ``kinds``) yielded undecoded, as a message whose only field ``payload``
    is the payload zero-padded to its full length, for a caller that decodes a block at once."""
    data = Path(path).read_bytes()
    decoders = _fast_decoders(kinds)
    other_ids = {getattr(mavlink2, f"MAVLINK_MSG_ID_{name}") for name in others}
    mav = mavlink2.MAVLink(None)
    mav.robust_parsing = True
    i, n = 0, len(data)
    while i + PREFIX.size < n:
        (t_us,) = PREFIX.unpack_from(data, i)
        i += PREFIX.size
        if data[i] == 0xFD and i + 10 <= n:
            plen = data[i + 1]
            length = 12 + plen + 13 * (data[i + 2] & 0x01)
            msg_id = data[i + 7] | (data[i + 8] << 8) | (data[i + 9] << 16)
            header = 10
        elif data[i] == 0xFE and i + 6 <= n:
            plen = data[i + 1]
            length, msg_id, header = 8 + plen, data[i + 5], 6
        else:
            return
        if i + length > n:
            return
        decoder = decoders.get(msg_id)
        if decoder is not None:
            name, unpacker, layout = decoder
            payload = data[i + header:i + header + plen].ljust(unpacker.size, b"\0")[:unpacker.size]
            component = data[i + 6 if header == 10 else i + 4]
            if name in raw:
                yield t_us, FastMessage(name, component, {"payload": payload})
                i += length
                continue
            values = unpacker.unpack(payload)
            fields, k = {}, 0
            for field_name, count in layout:
                if count:
                    fields[field_name] = list(values[k:k + count])
                    k += count
                else:
                    fields[field_name] = values[k]
                    k += 1
            yield t_us, FastMessage(name, component, fields)
        elif msg_id in other_ids:
            for msg in mav.parse_buffer(data[i:i + length]) or []:
                if msg.get_type() != "BAD_DATA":
                    yield t_us, msg
        i += length
