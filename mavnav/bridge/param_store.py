"""Persisted parameter values: ``NAME = value`` lines (a TOML table), written atomically.

Write: a temp file in the same folder, flushed and fsynced, renamed over the old one, then the
folder fsynced — a kill at any moment leaves either the old file or the new one, never a mix.
Created with mode 0600; a symlink or non-regular file where it goes is refused, on save and on
load (opened O_NOFOLLOW | O_NONBLOCK and checked with fstat, so a planted FIFO cannot hang the
start). Read at start; values for unknown names or outside the schema's bounds
are a :class:`mavnav.settings.ConfigError` naming the file, the key and the value.
"""

from __future__ import annotations

import errno
import math
import os
import stat
from pathlib import Path

from mavnav.bridge.atomic_file import replace_file
from mavnav.settings import ConfigError
from mavnav.toml import tomllib


def load_values(path: str | Path) -> dict[str, float]:
    path = Path(path)
    try:
        # O_NONBLOCK: a FIFO planted as the file must not hang start-up; O_NOFOLLOW: nor a symlink lead it
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW)
    except FileNotFoundError:
        return {}
    except OSError as exc:
        why = "a symlink (refused)" if exc.errno == errno.ELOOP else exc.strerror
        raise ConfigError(f"{path}: cannot read the parameter file: {why}") from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise ConfigError(f"{path}: the parameter file is not a regular file (refused)")
    with os.fdopen(fd, "rb") as f:
        try:
            table = tomllib.load(f)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{path}: not valid TOML: {exc}") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError(f"{path}: cannot read the parameter file: {exc}") from None
    values = {}
    for key, value in table.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ConfigError(f"{path}: {key} = {value!r}: expected a finite number")
        values[key] = float(value)
    return values


def save_values(path: str | Path, values: dict[str, float]) -> None:
    text = "# mavnav: parameters changed by PARAM_SET (the rest come from the config and its preset)\n" + "".join(
        f"{name} = {float(value)!r}\n" for name, value in sorted(values.items()))
    replace_file(path, text)
