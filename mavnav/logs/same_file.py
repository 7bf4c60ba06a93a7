"""Refuse to write an output over one of the inputs (``mavnav replay X -o X`` once truncated X).

Checked before anything is opened for writing. "The same file" is what the file system says
(device and inode), so a hard link, a symlink or another spelling of the input's path counts.
"""

from __future__ import annotations

import os
from pathlib import Path

from mavnav.settings import ConfigError


class SameFileError(ConfigError):
    """The output path names an input file; ``str()`` says which."""


def refuse_overwriting_inputs(output: str | Path, *inputs: str | Path | None) -> None:
    """Raise :class:`SameFileError` if ``output`` exists and is the same file as any input."""
    try:
        out = os.stat(output)
    except FileNotFoundError:
        return                                   # a new file cannot be an input
    except OSError:
        return                                   # let the writer report what is wrong with it
    for src in inputs:
        if src is None:
            continue
        try:
            st = os.stat(src)
        except OSError:
            continue
        if (st.st_dev, st.st_ino) == (out.st_dev, out.st_ino):
            how = "is" if os.path.abspath(output) == os.path.abspath(src) else "is the same file as (a link to)"
            raise SameFileError(f"output {output} {how} the input {src}: refusing to overwrite it; "
                                f"choose another -o")
