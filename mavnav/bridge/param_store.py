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
    path = Path(path)
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)   # the state folder, on first save
    _refuse_unsafe_target(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    text = "# mavnav: parameters changed by PARAM_SET (the rest come from the config and its preset)\n" + "".join(
        f"{name} = {float(value)!r}\n" for name, value in sorted(values.items()))
    fd = _create_exclusive(tmp)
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


def _refuse_unsafe_target(path: Path) -> None:
    """A symlink or a non-regular file (FIFO, device) where the parameter file goes is refused."""
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    if stat.S_ISLNK(mode):
        raise OSError(errno.ELOOP, f"{path} is a symlink: refusing to write through it")
    if not stat.S_ISREG(mode):
        raise OSError(errno.EINVAL, f"{path} is not a regular file: refusing to replace it")


def _create_exclusive(tmp: Path) -> int:
    """The temp file, created new (O_EXCL, O_NOFOLLOW): a planted file or symlink there is removed, never
    written through."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW
    try:
        return os.open(tmp, flags, 0o600)
    except FileExistsError:
        tmp.unlink()                 # removes a symlink itself, not its target
        return os.open(tmp, flags, 0o600)
