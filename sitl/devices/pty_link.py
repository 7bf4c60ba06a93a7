"""A real pty pair carrying a fake serial device's bytes, for drivers that open a tty with pyserial.

The driver opens :attr:`PtyLink.path`, a symlink to the pty's slave (as a udev rule would give
``/dev/ttyGPS``), so :meth:`unplug` / :meth:`replug` can make the device vanish and come back
under the same name. The baud the host set is read from the pty's termios (master and slave
share it), so the fake can tell when the host talks at the wrong baud.
"""

from __future__ import annotations

import os
import pty
import termios
import tty
from pathlib import Path

_BAUDS = {getattr(termios, f"B{b}"): b for b in (4800, 9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600)}


class PtyLink:
    def __init__(self, device, path: str | Path) -> None:
        self.device = device
        self.path = Path(path)
        self._master: int | None = None
        self.replug()

    def replug(self) -> None:
        master, slave = pty.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        self._slave_name = os.ttyname(slave)
        os.close(slave)     # the host opens it by name
        self._master = master
        tmp = self.path.with_name(self.path.name + ".new")
        tmp.unlink(missing_ok=True)
        tmp.symlink_to(self._slave_name)
        tmp.replace(self.path)

    def unplug(self) -> None:
        if self._master is not None:
            os.close(self._master)
            self._master = None
        self.path.unlink(missing_ok=True)

    def host_baud(self) -> int:
        return _BAUDS.get(termios.tcgetattr(self._master)[5], 0)

    def pump(self) -> None:
        """Move bytes both ways once (call it from the test or simulation loop)."""
        if self._master is None:
            return
        baud = self.host_baud()
        try:
            data = os.read(self._master, 4096)
        except (BlockingIOError, OSError):
            data = b""
        if data:
            self.device.receive(data, baud)
        out = self.device.transmit(baud)
        if out:
            try:
                os.write(self._master, out)
            except OSError:
                pass

    def close(self) -> None:
        self.unplug()
