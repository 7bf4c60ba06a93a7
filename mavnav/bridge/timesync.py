"""TIMESYNC both ways (https://mavlink.io/en/services/timesync.html).

- A request (tc1 = 0) is answered at once: tc1 = our monotonic clock in ns, ts1 echoed, and the
  target fields set to the requester, so PX4 keeps the reply to itself instead of forwarding it
  to every GCS link.
- We send our own request to the autopilot every ``period_us`` (ts1 = our clock); a reply whose
  ts1 is one of ours gives the link's round trip ``rtt = now − ts1`` and the offset of the
  autopilot's clock ``tc1 − (ts1 + now)/2``, both smoothed (the first sample sets them; then an
  exponential filter; a round trip above 10 ms, a queued reply, is not used for the offset).
"""

from __future__ import annotations

import math
from collections import deque

from mavnav.bridge import messages

PERIOD_US = 1_000_000
MAX_RTT_FOR_OFFSET_US = 10_000
SMOOTHING = 0.2


class TimeSync:
    def __init__(self, period_us: int = PERIOD_US) -> None:
        self._period_us = period_us
        self._next_us = 0
        self._pending: deque[int] = deque(maxlen=8)    # our ts1 (ns) awaiting an answer
        self.rtt_us = math.nan
        self.offset_ns = math.nan
        self.replies = 0
        self.answered = 0

    def on_timesync(self, msg, now_us: int) -> list:
        """A request is answered; a reply to one of our requests updates the round trip and offset."""
        if msg.tc1 == 0:
            self.answered += 1
            return [messages.timesync(now_us * 1000, msg.ts1, msg.get_srcSystem(), msg.get_srcComponent())]
        if msg.ts1 in self._pending:
            self._pending.remove(msg.ts1)
            self.replies += 1
            rtt_us = now_us - msg.ts1 / 1000
            offset_ns = msg.tc1 - (msg.ts1 + now_us * 1000) / 2
            self.rtt_us = rtt_us if math.isnan(self.rtt_us) else self.rtt_us + SMOOTHING * (rtt_us - self.rtt_us)
            if rtt_us <= MAX_RTT_FOR_OFFSET_US or math.isnan(self.offset_ns):
                self.offset_ns = offset_ns if math.isnan(self.offset_ns) else (
                    self.offset_ns + SMOOTHING * (offset_ns - self.offset_ns))
        return []

    def request(self, now_us: int, target_system: int, target_component: int):
        """Our next request to the autopilot, when one is due (else None)."""
        if now_us < self._next_us:
            return None
        self._next_us = now_us + self._period_us
        ts1 = now_us * 1000
        self._pending.append(ts1)
        return messages.timesync(0, ts1, target_system, target_component)

    def summary(self) -> str:
        if math.isnan(self.rtt_us):
            return "timesync -"
        return f"timesync rtt {self.rtt_us / 1000:.1f}ms offset {self.offset_ns / 1e6:+.1f}ms"
