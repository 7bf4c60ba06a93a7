"""The STATUSTEXT queue: bounded, de-duplicated, safety texts before refusal chatter.

A flood of refused PARAM_SETs (each with its own value, so each a new text) must neither grow
memory nor push "IMU lost" out of the queue. So:

- two queues: *safety* (everything the bridge reports about sensors and the filter) and
  *chatter* (refusals: bad PARAM_SET, unknown parameter), popped safety first;
- each is bounded; when the safety queue is full a newcomer is dropped unless it is more severe
  than the least severe text queued, which it then replaces (so a WARNING flood never evicts
  "IMU lost", a CRITICAL); when the chatter queue is full the newcomer is dropped; drops are
  counted;
- the "same text within ``repeat_us`` is dropped" memory holds at most ``memory`` texts: entries
  older than ``repeat_us`` are pruned first, then the oldest.

MAV_SEVERITY numbers run from 0 (EMERGENCY) to 7 (DEBUG): lower is more severe.
"""

from __future__ import annotations

from collections import OrderedDict, deque
from dataclasses import dataclass

SAFETY_SLOTS = 16
CHATTER_SLOTS = 4
MEMORY_TEXTS = 256


@dataclass
class TextQueueStats:
    queued: int = 0
    repeats: int = 0
    dropped_safety: int = 0
    dropped_chatter: int = 0


class TextQueue:
    def __init__(self, repeat_us: int, safety_slots: int = SAFETY_SLOTS, chatter_slots: int = CHATTER_SLOTS,
                 memory: int = MEMORY_TEXTS) -> None:
        self._repeat_us = repeat_us
        self._safety: list[tuple[int, int, str]] = []          # (severity, seq, text)
        self._chatter: deque[tuple[int, str]] = deque()
        self._slots = (safety_slots, chatter_slots)
        self._memory = memory
        self._recent: OrderedDict[str, int] = OrderedDict()
        self._seq = 0
        self.stats = TextQueueStats()

    def __len__(self) -> int:
        return len(self._safety) + len(self._chatter)

    def _seen_recently(self, text: str, now_us: int) -> bool:
        last = self._recent.get(text)
        if last is not None and now_us - last < self._repeat_us:
            return True
        self._recent[text] = now_us
        self._recent.move_to_end(text)
        if len(self._recent) > self._memory:
            while self._recent and now_us - next(iter(self._recent.values())) >= self._repeat_us:
                self._recent.popitem(last=False)
            while len(self._recent) > self._memory:
                self._recent.popitem(last=False)
        return False

    def push(self, severity: int, text: str, now_us: int, chatter: bool = False) -> None:
        if self._seen_recently(text, now_us):
            self.stats.repeats += 1
            return
        self.stats.queued += 1
        if chatter:
            if len(self._chatter) >= self._slots[1]:
                self.stats.dropped_chatter += 1
                return
            self._chatter.append((severity, text))
            return
        self._seq += 1
        if len(self._safety) >= self._slots[0]:
            worst = max(self._safety)                  # least severe; the newest of those
            if (severity, self._seq) > worst:
                self.stats.dropped_safety += 1
                return
            self._safety.remove(worst)
            self.stats.dropped_safety += 1
        self._safety.append((severity, self._seq, text))

    def pop(self) -> tuple[int, str] | None:
        """The next text to send: the most severe safety text (oldest first), else chatter."""
        if self._safety:
            best = min(self._safety)
            self._safety.remove(best)
            return best[0], best[2]
        if self._chatter:
            return self._chatter.popleft()
        return None

    def memory_size(self) -> int:
        return len(self._recent)
