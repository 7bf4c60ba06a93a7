"""A resumable cache of scored replays: one JSON line per (log, settings, parameter values).

``mavnav tune`` runs a deterministic optimiser over a deterministic objective, so a run that was
stopped (Ctrl-C, a lost session, a killed cluster) and started again with the same arguments
asks for the same points in the same order: those come from this file at once, and the search
goes on where it stopped. A line is appended and flushed as soon as its replay finishes, so a
stop loses only the replays in flight; a line cut by a crash is skipped on reading.

The key is a SHA-256 of the log's bytes, the settings that shape a replay (the config file, the
noise preset, the model, the mavnav version) and the exact
parameter values (``repr``); anything else changed means a new key. A change to the estimator's
code without a new version is not seen: delete the cache file after changing mavnav itself.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from mavnav.logs.evaluate import ReplayOutcome


def file_digest(path: str | Path) -> str:
    """SHA-256 of a file's bytes, or ``"absent"``."""
    p = Path(path)
    return hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "absent"


def point_key(log_digest: str, settings_digest: str, changes: tuple[tuple[str, float], ...]) -> str:
    """The cache key of one replay: log, settings, and the parameter values exactly."""
    text = json.dumps([log_digest, settings_digest, sorted((n, repr(float(v))) for n, v in changes)])
    return hashlib.sha256(text.encode()).hexdigest()


class EvalCache:
    """Scored replays by key, read from and appended to ``path`` (None: in memory only)."""

    def __init__(self, path: str | Path | None) -> None:
        self.path = Path(path) if path else None
        self._entries: dict[str, ReplayOutcome] = {}
        self.loaded = 0
        self.skipped = 0
        if self.path is not None and self.path.is_file():
            for line in self.path.read_text().splitlines():
                try:
                    row = json.loads(line)
                    self._entries[row["key"]] = ReplayOutcome.from_json(row["outcome"])
                except (ValueError, KeyError, TypeError):
                    self.skipped += 1          # a line cut by a crash, or not ours
            self.loaded = len(self._entries)
        self._file = open(self.path, "a") if self.path is not None else None  # noqa: SIM115 - closed by close()

    def get(self, key: str) -> ReplayOutcome | None:
        return self._entries.get(key)

    def put(self, key: str, outcome: ReplayOutcome, label: dict | None = None) -> None:
        self._entries[key] = outcome
        if self._file is not None:
            self._file.write(json.dumps({"key": key, "point": label or {}, "outcome": outcome.to_json()}) + "\n")
            self._file.flush()

    def __len__(self) -> int:
        return len(self._entries)

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
