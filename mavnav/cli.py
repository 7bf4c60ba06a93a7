"""Command-line interface: ``mavnav <command>`` (console script) or ``python -m mavnav``.

Each subcommand lives in :mod:`mavnav.commands` and is imported only when it runs, so that
``mavnav --help`` stays fast and only ``mavnav sitl`` ever imports the simulator.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from pathlib import Path

# name -> (module in mavnav.commands or None while not built yet, one-line help)
COMMANDS: dict[str, tuple[str | None, str]] = {
    "run": ("run_cmd", "run the bridge on the real buses of the companion computer"),
    "sitl": ("sitl_cmd", "software-in-the-loop: simulated vehicle -> real drivers -> EKF -> MAVLink"),
    "replay": ("replay_cmd", "run the estimator over a recorded .tlog"),
    "import": ("import_cmd", "convert a PX4 ULog, ArduPilot .bin or NMEA capture into a .tlog"),
    "compare": ("compare_cmd", "compare our estimate with a reference or truth"),
    "allan": ("allan_cmd", "Allan deviation of recorded IMU data, and a noise preset from it"),
    "plot": ("plot_cmd", "the thesis's figure set from a .tlog"),
    "params": ("params_cmd", "list the parameters a ground station sees"),
    "config": ("config_cmd", "check a configuration file"),
    "sonar-address": ("sonar_address_cmd", "change the MB1242's I2C address (asks for confirmation)"),
}


def default_config_dir() -> Path:
    """``./config`` if it exists, else the config folder of the source tree mavnav runs from."""
    here = Path.cwd() / "config"
    return here if here.is_dir() else Path(__file__).resolve().parents[1] / "config"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mavnav", description="MAVLink companion-computer navigation bridge (drivers -> EKF -> autopilot)"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if module is None:
            p.add_argument("rest", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
        else:
            importlib.import_module(f"mavnav.commands.{module}").add_arguments(p)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    module, _ = COMMANDS[args.command]
    if module is None:
        print(f"mavnav {args.command}: not implemented yet", file=sys.stderr)
        return 2
    return int(importlib.import_module(f"mavnav.commands.{module}").run(args) or 0)
