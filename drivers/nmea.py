"""NMEA 0183 and MediaTek PMTK helpers for the LS20031 (MT3339): checksums, PMTK sentences,
line assembly and strict parsing. Pure functions and one small byte buffer.

pynmea2 pitfalls handled here (SPEC.md §2): junk before ``$`` would lose the line, so each line
starts at its last ``$``; a checksum is required (``check=True``); its stream reader wants str.
pynmea2 frames and checks the sentence; the fields are decoded here from its raw strings
(:mod:`mavnav.drivers.nmea_fields`), because its ``latitude`` accepts any hemisphere letter.
"""

from __future__ import annotations

import functools
import operator

import pynmea2

MAX_LINE_BYTES = 120   # NMEA allows 82; anything much longer is noise


def checksum(body: str) -> int:
    """XOR of the characters between ``$`` and ``*``."""
    return functools.reduce(operator.xor, body.encode("ascii"), 0)


def sentence(body: str) -> bytes:
    """``$<body>*HH\\r\\n`` as bytes."""
    return f"${body}*{checksum(body):02X}\r\n".encode("ascii")


def pmtk_baud(baud: int) -> bytes:
    """PMTK251: set the UART baud (the receiver forgets it on power loss)."""
    return sentence(f"PMTK251,{baud}")


def pmtk_output(with_rmc: bool) -> bytes:
    """PMTK314 with its 19 fields: GGA (and RMC) once per fix (SPEC.md §2, Table 4.1 erratum)."""
    fields = [0] * 19
    fields[3] = 1                 # GGA
    if with_rmc:
        fields[1] = 1             # RMC
    return sentence("PMTK314," + ",".join(map(str, fields)))


def pmtk_rate(rate_hz: int) -> bytes:
    """PMTK220: fix interval in ms."""
    return sentence(f"PMTK220,{round(1000 / rate_hz)}")


def pmtk_command(data: bytes) -> str:
    """The command number of a PMTK sentence (``b'$PMTK220,100*2F'`` → ``'220'``)."""
    return data.decode("ascii").lstrip("$").split(",", 1)[0].removeprefix("PMTK")


class LineBuffer:
    """Accumulates serial bytes and yields complete lines; counts what it has to drop."""

    def __init__(self) -> None:
        self._buf = bytearray()
        self.dropped = 0

    def clear(self) -> None:
        """Forget a partial line (after the port was reopened)."""
        self._buf.clear()

    def feed(self, data: bytes) -> list[str]:
        self._buf += data
        lines = []
        while True:
            end = self._buf.find(b"\n")
            if end < 0:
                if len(self._buf) > MAX_LINE_BYTES:   # no newline in sight: noise
                    self._buf.clear()
                    self.dropped += 1
                break
            raw = bytes(self._buf[:end]).rstrip(b"\r")
            del self._buf[:end + 1]
            line = self._clean(raw)
            if line is None:
                if raw.strip():
                    self.dropped += 1
            else:
                lines.append(line)
        return lines

    @staticmethod
    def _clean(raw: bytes) -> str | None:
        start = raw.rfind(b"$")
        if start < 0 or len(raw) - start > MAX_LINE_BYTES:
            return None
        try:
            return raw[start:].decode("ascii")
        except UnicodeDecodeError:
            return None


def parse(line: str) -> pynmea2.NMEASentence:
    """Parse one line, checksum required; raises ``pynmea2.ParseError`` (or ValueError) otherwise."""
    if "*" not in line:
        raise pynmea2.ChecksumError("checksum missing", line)
    return pynmea2.parse(line, check=True)


def parse_pmtk(line: str) -> list[str]:
    """Fields of a checksummed ``$PMTK...`` line (``['PMTK001', '314', '3']``); ValueError if bad."""
    body, star, given = line[1:].partition("*")
    if not star or len(given) < 2 or int(given[:2], 16) != checksum(body):
        raise ValueError(f"bad PMTK checksum: {line!r}")
    return body.split(",")
