"""Persisted parameter values: ``NAME = value`` lines (a TOML table), written atomically.

Write: a temp file in the same folder, flushed and fsynced, renamed over the old one, then the
folder fsynced — a kill at any moment leaves either the old file or the new one, never a mix.
Created with mode 0600. Read at start; values for unknown names or outside the schema's bounds
are a :class:`mavnav.settings.ConfigError` naming the file, the key and the value.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from mavnav.settings import ConfigError
from mavnav.toml import tomllib


def load_values(path: str | Path) -> dict[str, float]:
    path = Path(path)
    if not path.exists():
        return {}
    try:
        with open(path, "rb") as f:
            table = tomllib.load(f)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    values = {}
    for key, value in table.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ConfigError(f"{path}: {key} = {value!r}: expected a finite number")
        values[key] = float(value)
    return values


def save_values(path: str | Path, values: dict[str, float]) -> None:
    path = Path(path)
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)   # the state folder, on first save
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    text = "# mavnav: parameters changed by PARAM_SET (the rest come from the config and its preset)\n" + "".join(
        f"{name} = {float(value)!r}\n" for name, value in sorted(values.items()))
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    dir_fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)
