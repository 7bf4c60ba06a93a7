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


def read_tlog(path: str | Path) -> Iterator[tuple[int, object]]:
    """(timestamp µs, message) for every whole frame; stops at a truncated or corrupt tail."""
    data = Path(path).read_bytes()
    mav = mavlink2.MAVLink(None)
    mav.robust_parsing = True
    i = 0
    while i + PREFIX.size < len(data):
        (t_us,) = PREFIX.unpack_from(data, i)
        i += PREFIX.size
        magic = data[i]
        if magic == 0xFD and i + 10 <= len(data):
            length = 12 + data[i + 1] + 13 * (data[i + 2] & 0x01)
        elif magic == 0xFE and i + 6 <= len(data):
            length = 8 + data[i + 1]
        else:
            return
        if i + length > len(data):
            return                          # cut mid-frame
        for msg in mav.parse_buffer(data[i:i + length]) or []:
            if msg.get_type() != "BAD_DATA":
                yield t_us, msg
        i += length
