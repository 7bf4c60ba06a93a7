"""Telling the ground station that the signing timestamp is not being saved.

:class:`mavnav.bridge.signing.Signer` goes on signing when the disk refuses its reserved window
(full, read-only, the state folder's permissions), and counts what that costs
(``persist_errors``, ``beyond_reserve``). That is invisible in flight unless said: after a
restart, timestamps sent beyond the saved window may be used again, and a receiver that kept
the old stream would refuse them as replays. So, via the bridge's STATUSTEXT path, as warnings:

- the first refused write of an episode: ``signing timestamp not saved: PATH: WHY``;
- the first frame signed beyond the saved window (30 s of timestamps later, after the window's
  renewal has kept failing): ``signed beyond the saved timestamp: a restart may reuse timestamps``;
- INFO ``signing timestamp saved again`` once the file is ahead of every timestamp sent and no
  write has failed for :data:`CLEAR_US` (hysteresis: a disk failing every few seconds is one
  episode, not a stream of texts; the writer retries every second).

There is no SYS_STATUS bit for it: MAV_SYS_STATUS_SENSOR has none for signing or a state file
(LOGGING is the flight log's), and a set bit would make QGC show a sensor failure.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink2

CLEAR_US = 10_000_000


class SigningNotices:
    """Watch one :class:`Signer` (or None) on every tick; :meth:`check` gives the texts to send."""

    def __init__(self, signer) -> None:
        self._signer = signer if signer is not None and signer.reserve is not None else None
        self._errors_seen = 0
        self._failing = False
        self._told_beyond = False
        self._quiet_since_us: int | None = None

    @property
    def failing(self) -> bool:
        return self._failing

    def check(self, now_us: int) -> list[tuple[int, str]]:
        """``[(severity, text)]`` for what changed since the last call (usually nothing)."""
        signer = self._signer
        if signer is None:
            return []
        out = []
        errors = signer.persist_errors          # counted by the writer thread: read once
        if errors > self._errors_seen:
            self._errors_seen, self._quiet_since_us = errors, None
            if not self._failing:
                self._failing = True
                out.append((mavlink2.MAV_SEVERITY_WARNING, f"signing timestamp not saved: {signer.reserve.last_error}"))
        if self._failing and signer.beyond_reserve and not self._told_beyond:
            self._told_beyond = True
            out.append((mavlink2.MAV_SEVERITY_WARNING,
                        "signed beyond the saved timestamp: a restart may reuse timestamps"))
        if self._failing and errors == self._errors_seen and signer.reserve.durable > signer.timestamp:
            if self._quiet_since_us is None:
                self._quiet_since_us = now_us
            elif now_us - self._quiet_since_us >= CLEAR_US:
                self._failing = self._told_beyond = False
                self._quiet_since_us = None
                out.append((mavlink2.MAV_SEVERITY_INFO, "signing timestamp saved again"))
        return out
