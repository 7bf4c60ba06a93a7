"""A one-line progress bar on a terminal (stderr), silent when the stream is not a terminal."""

from __future__ import annotations

import sys


class Progress:
    """``label [#####.....] done/total note``, redrawn in place; :meth:`close` ends the line.

    ``total`` may grow (an optimiser does not know its evaluation count in advance); ``enabled``
    defaults to whether the stream is a terminal, so logs and pipes stay clean.
    """

    def __init__(self, label: str, total: int, stream=None, enabled: bool | None = None, width: int = 30) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.label, self.total, self.done, self.width = label, max(1, total), 0, width
        self.note = ""

    def advance(self, n: int = 1, note: str | None = None) -> None:
        self.done += n
        self.total = max(self.total, self.done)
        if note is not None:
            self.note = note
        self.draw()

    def draw(self) -> None:
        if not self.enabled:
            return
        filled = round(self.width * self.done / self.total)
        bar = "#" * filled + "." * (self.width - filled)
        self.stream.write(f"\r{self.label} [{bar}] {self.done}/{self.total} {self.note}\033[K")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.done:
            self.stream.write("\n")
            self.stream.flush()
