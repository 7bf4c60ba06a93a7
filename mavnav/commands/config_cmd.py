"""``mavnav config check FILE``: validate a config and print it resolved, defaults included."""

from __future__ import annotations

import argparse

from mavnav.config import load_config, load_preset, preset_path
from mavnav.settings import ConfigError, describe


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", required=True)
    check = sub.add_parser("check", help="validate FILE and print the resolved config")
    check.add_argument("file")


def run(args: argparse.Namespace) -> int:
    try:
        config = load_config(args.file)
        params = load_preset(preset_path(config), config.imu.sample_rate_hz)
    except ConfigError as exc:
        print(f"error: {exc}")
        return 1
    print(f"# {args.file}: OK")
    print("\n".join(describe(config)))
    print(f"# noise preset {preset_path(config)} (per-sample sigma after conversion)")
    print("\n".join(f"preset.{line}" for line in describe(params)))
    return 0
