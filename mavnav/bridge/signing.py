"""MAVLink 2 message signing, done by us (pymavlink 2.4.50 falls short of the spec).

What pymavlink gets wrong and this module does instead (https://mavlink.io/en/guide/message_signing.html):

- It stores an incoming frame's timestamp *before* checking the signature, so one forged frame
  stamped 2⁴⁸−1 locks the real ground station out. Here the signature is checked first and the
  stream table and our own timestamp change only for a frame that verified.
- Its outgoing timestamp starts at the wall clock and then only counts frames, so it falls
  behind real time (a receiver that starts later refuses everything). Here every outgoing frame
  gets ``max(previous + 1, wall time)``, in 10 µs units since 2015-01-01 UTC.
- Nothing is persisted. Here a window of timestamps is reserved on disk: the state file holds
  a value one minute (of timestamps) *ahead* of what we send (the spec's rule for systems
  without a real-time clock, such as the Odroid-XU4 whose wall clock starts before 2015), so
  after a restart or kill -9 we start at ``max(wall time, persisted)``, which is above every
  timestamp sent before, and the file never goes down. The window is renewed when half of it
  is used, by a writer thread (:class:`TimestampReserve`): the atomic replace with its two
  fsyncs never runs on the thread that signs frames (the loop), and it has 30 s of timestamps
  to land. Only the first reservation, at start-up before anything is sent, is written inline.
  If the disk refuses (full, read-only) we go on signing, retrying every second, and count the
  frames signed beyond the reserved window (``Signer.beyond_reserve``): after a restart those
  few could be refused by a receiver as replays, which is better than going silent.

The key file (one format, read by :func:`load_signing_key`, written by
:func:`write_signing_key` and ``mavnav signing keygen``): a file of exactly 32 bytes that is not
a line of printable text is the raw key; anything else is a passphrase — the file's first line
without its line ending, UTF-8 — and the key is its SHA-256, which is what MAVProxy's
``signing setup PASSPHRASE`` and QGroundControl's signing key field compute. Mode 0600: the file
is refused if group or others can read it.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import stat
import threading
from collections import OrderedDict
from collections.abc import Callable
from pathlib import Path

from mavnav.bridge.atomic_file import replace_file

SIGNING_EPOCH_US = 1_420_070_400_000_000   # 2015-01-01 00:00:00 UTC, the signing timestamp's origin
KEY_BYTES = 32
SIGNATURE_BYTES = 13                        # link id, 48-bit timestamp, 48-bit signature
TIMESTAMP_MAX = 2**48 - 1
NEW_STREAM_WINDOW = 6_000_000               # a new stream may be up to 1 min behind us (10 µs units)
PERSIST_AHEAD = 6_000_000                   # the state file runs 1 min ahead of what we send
RENEW_LEFT = PERSIST_AHEAD // 2             # renew the reservation when 30 s of it are left
RETRY_S = 1.0                               # a failed reservation is tried again after this
MAX_STREAMS = 256                           # (link id, system, component) triples remembered


class SigningError(ValueError):
    """A signing key or timestamp file that must not be used; the message says why."""


def _is_text_line(data: bytes) -> bool:
    body = data[:-1] if data.endswith(b"\n") else data
    return body.isascii() and all(32 <= b < 127 or b == 9 for b in body.rstrip(b"\r"))


def key_from_file_bytes(data: bytes) -> bytes:
    """The 32-byte key a key file's content stands for (see the module docstring)."""
    if len(data) == KEY_BYTES and not _is_text_line(data):
        return data
    line = data.split(b"\n", 1)[0].rstrip(b"\r")
    if not line:
        raise SigningError("empty passphrase (first line of the key file)")
    return hashlib.sha256(line).digest()


def load_signing_key(path: str | Path) -> bytes:
    """Read a key file: refused if others can read it (it authorises PARAM_SET in flight)."""
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
    except FileNotFoundError:
        raise SigningError(f"{path}: signing key file not found") from None
    except OSError as exc:
        raise SigningError(f"{path}: cannot open signing key ({exc.strerror})") from None
    with os.fdopen(fd, "rb") as f:
        mode = os.fstat(f.fileno()).st_mode
        if not stat.S_ISREG(mode):
            raise SigningError(f"{path}: signing key is not a regular file")
        if mode & (stat.S_IRWXG | stat.S_IRWXO):
            raise SigningError(f"{path}: signing key is readable by others (mode {stat.S_IMODE(mode):04o}); "
                               f"run chmod 600 {path}")
        data = f.read(4096)
    try:
        return key_from_file_bytes(data)
    except SigningError as exc:
        raise SigningError(f"{path}: {exc}") from None


def write_signing_key(path: str | Path, passphrase: str | None = None, key: bytes | None = None) -> bytes:
    """Create a key file, mode 0600, from a passphrase or a raw key; returns the key.

    Refuses to overwrite an existing file (a lost key locks you out of a signed vehicle)."""
    if (passphrase is None) == (key is None):
        raise ValueError("give a passphrase or a raw key")
    if passphrase is not None:
        if not passphrase or "\n" in passphrase or "\r" in passphrase:
            raise SigningError("a passphrase is one non-empty line")
        data = passphrase.encode() + b"\n"
    else:
        if len(key) != KEY_BYTES or _is_text_line(key):
            raise SigningError(f"a raw key is {KEY_BYTES} bytes that are not a line of text")
        data = key
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o600)
    except FileExistsError:
        raise SigningError(f"{path}: already exists; remove it first if you mean to replace the key") from None
    with os.fdopen(fd, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    return key_from_file_bytes(data)


def signing_units(wall_time_us: int) -> int:
    """Wall time in the signing timestamp's units (10 µs since 2015); 0 before 2015."""
    return min(TIMESTAMP_MAX, max(0, (wall_time_us - SIGNING_EPOCH_US) // 10))


def read_timestamp(path: Path | None) -> int:
    """The persisted timestamp, 0 if there is none yet; a damaged file is a :class:`SigningError`."""
    if path is None or not path.exists():
        return 0
    try:
        text = path.read_text().strip()
        value = int(text)
    except (OSError, ValueError, UnicodeError):
        raise SigningError(f"{path}: signing timestamp file is not one integer; restore it, or delete it only "
                           f"if this computer's clock is right (old signed frames could be replayed)") from None
    if not 0 <= value <= TIMESTAMP_MAX:
        raise SigningError(f"{path}: signing timestamp {value} outside 0..2^48-1")
    return value


def write_timestamp(path: Path, value: int) -> None:
    """Atomically replace the timestamp file (:func:`mavnav.bridge.atomic_file.replace_file`)."""
    replace_file(path, f"{value}\n")


class TimestampReserve:
    """The reserved timestamp window on disk; :meth:`request` hands a new end to a writer thread.

    ``durable`` is the largest value known to be on disk (fsynced and renamed). The thread is
    started on the first request and is a daemon: a kill at any moment leaves the old file or
    the new one (:func:`mavnav.bridge.atomic_file.replace_file`).
    """

    def __init__(self, path: Path) -> None:
        self._path = path
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._wanted = 0
        self._thread: threading.Thread | None = None
        self.durable = 0
        self.errors = 0
        self.last_error = ""

    def write_now(self, value: int) -> None:
        """Reserve up to ``value`` on this thread (start-up only); on failure, leave it to the thread."""
        try:
            write_timestamp(self._path, value)
            self.durable = max(self.durable, value)
        except OSError as exc:
            self._failed(exc)
            self.request(value)

    def request(self, value: int) -> None:
        """Reserve up to ``value`` soon, without waiting for the disk."""
        with self._lock:
            self._wanted = max(self._wanted, value)
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name="signing-timestamp", daemon=True)
                self._thread.start()
        self._wake.set()

    def wait(self, timeout_s: float) -> bool:
        """Wait (up to ``timeout_s``) until every requested value is on disk; True if it is."""
        deadline = threading.Event()
        for _ in range(max(1, round(timeout_s / 0.01))):
            with self._lock:
                if self.durable >= self._wanted:
                    return True
            deadline.wait(0.01)
        return False

    def _failed(self, exc: OSError) -> None:
        self.errors += 1
        self.last_error = f"{self._path}: {exc.strerror or exc}"

    def _run(self) -> None:
        while True:
            self._wake.wait()
            self._wake.clear()
            with self._lock:
                value = self._wanted
            if value <= self.durable:
                continue
            try:
                write_timestamp(self._path, value)
                self.durable = value          # one int assignment: the signing thread reads it as is
            except OSError as exc:            # full disk, read-only: try again, the signing goes on
                self._failed(exc)
                self._wake.wait(RETRY_S)
                self._wake.set()


def signature(key: bytes, signed_part: bytes) -> bytes:
    """The spec's sha256_48(key + header + payload + CRC + link id + timestamp)."""
    return hashlib.sha256(key + signed_part).digest()[:6]


class Signer:
    """One key, our outgoing timestamp and the incoming streams' last timestamps.

    ``wall_time_us`` is injected (only drivers/clock.py reads clocks); ``state_path`` None keeps
    the timestamp in memory only (tests, replay).
    """

    def __init__(self, key: bytes, wall_time_us: Callable[[], int], state_path: Path | None = None) -> None:
        if len(key) != KEY_BYTES:
            raise SigningError(f"signing key is {len(key)} bytes, expected {KEY_BYTES}")
        self._key = key
        self._wall = wall_time_us
        self.timestamp = max(signing_units(wall_time_us()), read_timestamp(state_path))
        self._streams: OrderedDict[tuple[int, int, int], int] = OrderedDict()
        self.reserve = TimestampReserve(state_path) if state_path is not None else None
        self.beyond_reserve = 0         # frames signed above the window on disk (the disk refused)
        if self.reserve is not None:
            self.reserve.write_now(min(TIMESTAMP_MAX, self.timestamp + PERSIST_AHEAD))
        self._renew_at = self.timestamp + PERSIST_AHEAD - RENEW_LEFT

    @property
    def persist_errors(self) -> int:
        return self.reserve.errors if self.reserve is not None else 0

    def next_timestamp(self) -> int:
        """Strictly increasing, never below the wall clock; no disk access (see the module docstring)."""
        t = min(TIMESTAMP_MAX, max(self.timestamp + 1, signing_units(self._wall())))
        if self.reserve is not None:
            if t >= self._renew_at:
                self.reserve.request(min(TIMESTAMP_MAX, t + PERSIST_AHEAD))
                self._renew_at = t + PERSIST_AHEAD - RENEW_LEFT
            if t >= self.reserve.durable:
                self.beyond_reserve += 1
        self.timestamp = t
        return t

    def sign(self, unsigned_with_flag: bytes, link_id: int) -> bytes:
        """Append the signature block to a frame whose flag and CRC are already set."""
        block = bytes([link_id]) + self.next_timestamp().to_bytes(6, "little")
        signed_part = unsigned_with_flag + block
        return signed_part + signature(self._key, signed_part)

    def check(self, frame: bytes, system_id: int, component_id: int, commit: bool) -> str:
        """"" when a signed frame verifies, else why not. Only ``commit`` changes any state,
        and only after the signature matched."""
        signed_part, sig = frame[:-6], frame[-6:]
        if not hmac.compare_digest(signature(self._key, signed_part), sig):
            return "bad signature"
        link_id = frame[-SIGNATURE_BYTES]
        timestamp = int.from_bytes(frame[-12:-6], "little")
        stream = (link_id, system_id, component_id)
        last = self._streams.get(stream)
        if last is not None:
            if timestamp <= last:
                return "replayed or old timestamp"
        elif timestamp + NEW_STREAM_WINDOW < self.timestamp:
            return "new stream more than 1 min behind"
        if commit:
            self._streams[stream] = timestamp
            self._streams.move_to_end(stream)
            while len(self._streams) > MAX_STREAMS:
                self._streams.popitem(last=False)
            self.timestamp = max(self.timestamp, timestamp)
        return ""
