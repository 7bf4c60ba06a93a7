"""``mavnav sonar-address NEW``: change the MB1242's I2C address (8-bit form, e.g. 226).

The sensor stores the new address in its EEPROM, so the command asks for confirmation first
(``--yes`` skips it) and reminds the user to update ``sonar.address`` (7-bit) in the config.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

from mavnav.config import load_config
from mavnav.drivers.clock import MonotonicClock
from mavnav.drivers.mb1242 import Mb1242, check_new_address
from mavnav.settings import ConfigError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from mavnav.cli import add_config_argument

    parser.add_argument("new", type=lambda s: int(s, 0), help="new 8-bit address: even, not 0, 80, 164 or 170")
    add_config_argument(parser, "hardware.toml")
    parser.add_argument("--yes", action="store_true", help="do not ask for confirmation")


def run(args: argparse.Namespace, open_bus: Callable | None = None, ask: Callable[[str], str] = input) -> int:
    try:
        new = check_new_address(args.new)
        config = load_config(args.config)
    except (ValueError, ConfigError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    old = config.sonar.address
    prompt = (f"Change the MB1242 on {config.sonar.i2c_device} from {old << 1} ({old:#04x}) to {new} "
              f"({new >> 1:#04x} 7-bit)? It is stored in the sensor. [y/N] ")
    if not args.yes and ask(prompt).strip().lower() not in ("y", "yes"):
        print("not changed")
        return 1
    if open_bus is None:
        from mavnav.drivers.linux import LinuxI2c

        open_bus = LinuxI2c
    try:
        bus = open_bus(config.sonar.i2c_device)
        Mb1242(bus, MonotonicClock(), address=old).change_address(new)
    except OSError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(f"done: set sonar.address = {new >> 1:#04x} in {args.config}")
    return 0
