"""The codec: pymavlink's generated MAVLink 2 common-dialect class, never MAVLink 1.

The dialect module is imported directly (not through ``mavutil``), so environment variables
cannot switch the dialect or protocol version. One encoder carries our system/component ids
and the outgoing sequence; each link gets its own parser (partial frames are per link).

Signing (MAVLink 2, ``setup_signing`` semantics): with a key, outgoing frames are signed and
incoming ones must carry a valid signature; unsigned or badly signed frames are refused, except
the message ids in ``allow_unsigned`` (e.g. HEARTBEAT and RADIO_STATUS from a radio). The key file
holds 32 raw bytes, or a passphrase whose SHA-256 is the key (MAVProxy's ``signing setup``).
"""

from __future__ import annotations

import hashlib
import os
import stat
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink2

SIGNING_EPOCH_US = 1_420_070_400_000_000   # 2015-01-01 00:00:00 UTC, the signing timestamp's origin


class SigningError(ValueError):
    """A signing key file that must not be used; the message says why."""


def load_signing_key(path: str | Path) -> bytes:
    """Read a key file: refused if others can read it (it authorises PARAM_SET in flight)."""
    path = Path(path)
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        raise SigningError(f"{path}: signing key file not found") from None
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise SigningError(f"{path}: signing key is readable by others (mode {stat.S_IMODE(mode):04o}); "
                           f"run chmod 600 {path}")
    data = path.read_bytes()
    if len(data) == 32:
        return data
    text = data.strip()
    if not text:
        raise SigningError(f"{path}: empty signing key file")
    return hashlib.sha256(text).digest()


def write_signing_key(path: str | Path, passphrase: str) -> bytes:
    """Create a key file with mode 0600 from a passphrase (for set-up and tests)."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(passphrase + "\n")
    return hashlib.sha256(passphrase.encode()).digest()


class Codec:
    """Encoder for our messages plus one parser per link."""

    def __init__(self, system_id: int, component_id: int, signing_key: bytes | None = None,
                 wall_time_us: int = 0, allow_unsigned: frozenset[int] = frozenset()) -> None:
        self.system_id = system_id
        self.component_id = component_id
        self._key = signing_key
        self._allow_unsigned = allow_unsigned
        self.encoder = self._new(wall_time_us)
        if signing_key is not None:
            self.encoder.signing.sign_outgoing = True
        self._parsers: dict[str, mavlink2.MAVLink] = {}
        self._wall_time_us = wall_time_us

    def _new(self, wall_time_us: int) -> mavlink2.MAVLink:
        mav = mavlink2.MAVLink(None, srcSystem=self.system_id, srcComponent=self.component_id)
        mav.robust_parsing = True
        if self._key is not None:
            mav.signing.secret_key = self._key
            mav.signing.timestamp = max(0, (wall_time_us - SIGNING_EPOCH_US) // 10)
            mav.signing.link_id = 0
            mav.signing.allow_unsigned_callback = lambda _mav, msg_id: msg_id in self._allow_unsigned
        return mav

    @property
    def signing(self) -> bool:
        return self._key is not None

    def encode(self, message) -> bytes:
        """Frame one message (MAVLink 2; signed when a key is set)."""
        return message.pack(self.encoder)

    def decode(self, link_name: str, data: bytes) -> list:
        """Parse bytes from one link; bad frames come back as ``BAD_DATA`` messages, never raise."""
        parser = self._parsers.get(link_name)
        if parser is None:
            parser = self._parsers[link_name] = self._new(self._wall_time_us)
        return parser.parse_buffer(data) or []

    def rejected_signatures(self) -> int:
        return sum(p.signing.reject_count + p.signing.badsig_count for p in self._parsers.values())
