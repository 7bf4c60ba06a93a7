"""STATUSTEXT out: who is speaking, how often, and how long texts travel.

- Every text starts with ``mavnav: ``: MAVProxy and QGroundControl show every sysid-1 text as the
  autopilot's, so without it a user cannot tell our "GPS lost" from the flight controller's.
- At most one text per ``period_us`` (2/s), the same text again within ``repeat_us`` (5 s) is
  dropped, and the waiting texts are bounded (:class:`mavnav.bridge.text_queue.TextQueue`: 16
  sensor/filter texts, most severe first, plus 4 refusals that go only when none of those waits;
  256 remembered texts), so a storm of events can neither fill a 57600-bd radio, nor memory, nor
  push "IMU lost" out.
- A text longer than 50 characters goes as MAVLink 2 chunks: the same non-zero ``id``,
  ``chunk_seq`` 0, 1, ... (QGroundControl and MAVProxy join them); a short text has id 0.
- A text is cut to ``MAX_CHARS`` (ending "..."): an exception's text can be any length, and
  more than 255 chunks do not fit ``chunk_seq`` (uint8); a few hundred would flood a radio.
"""

from __future__ import annotations

from mavnav.bridge import convert, messages
from mavnav.bridge.text_queue import TextQueue

PREFIX = "mavnav: "
PERIOD_US = 500_000
REPEAT_US = 5_000_000
MAX_CHARS = 200                # with the prefix: at most 5 chunks


class StatusTexts:
    def __init__(self, period_us: int = PERIOD_US, repeat_us: int = REPEAT_US, prefix: str = PREFIX) -> None:
        self._period_us, self._repeat_us, self._prefix = period_us, repeat_us, prefix
        self._queue = TextQueue(repeat_us)
        self._next_us = 0
        self._next_id = 0
        self.sent = 0

    def notify(self, severity: int, text: str, now_us: int, chatter: bool = False) -> None:
        self._queue.push(severity, text, now_us, chatter)

    def __len__(self) -> int:
        return len(self._queue)

    def memory_size(self) -> int:
        return self._queue.memory_size()

    def due(self, now_us: int) -> list:
        """The chunks of the next text, if one may go now."""
        if not self._queue or now_us < self._next_us:
            return []
        self._next_us = now_us + self._period_us
        severity, text = self._queue.pop()
        text = self._prefix + text
        if len(text) > MAX_CHARS:
            text = text[:MAX_CHARS - 3] + "..."
        chunks = convert.statustext_chunks(text)
        text_id = 0
        if len(chunks) > 1:
            self._next_id = self._next_id % 65535 + 1          # 1…65535: 0 means "not chunked"
            text_id = self._next_id
        self.sent += 1
        return [messages.statustext(severity, chunk, text_id, seq) for seq, chunk in enumerate(chunks)]
