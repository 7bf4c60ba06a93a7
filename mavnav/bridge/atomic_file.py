"""Replace a small state file so that a kill or a full disk at any moment leaves the old file or the new
one, never a mix, and never writes through a planted symlink.

A temp file in the same folder is created new (``O_EXCL | O_NOFOLLOW``, mode 0600; a stale or planted
one there is removed first, which removes a symlink itself, not its target), written, flushed and
fsynced, renamed over the target, and the folder is fsynced. A symlink or a non-regular file (FIFO,
device, folder) at the target is refused with an ``OSError`` saying so. Used by the parameter file and
the signing timestamp.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path


def refuse_unsafe_target(path: Path) -> None:
    """``OSError`` if ``path`` is a symlink or exists as anything but a regular file."""
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    if stat.S_ISLNK(mode):
        raise OSError(errno.ELOOP, f"{path} is a symlink: refusing to write through it")
    if not stat.S_ISREG(mode):
        raise OSError(errno.EINVAL, f"{path} is not a regular file: refusing to replace it")


def _create_exclusive(tmp: Path) -> int:
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW
    try:
        return os.open(tmp, flags, 0o600)
    except FileExistsError:
        tmp.unlink()
        return os.open(tmp, flags, 0o600)


def replace_file(path: str | Path, text: str) -> None:
    """Atomically make ``path`` hold ``text`` (see the module docstring); its folder is created 0700."""
    path = Path(path)
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)   # the state folder, on first use
    refuse_unsafe_target(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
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
