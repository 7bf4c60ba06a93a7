"""``mavnav sitl``: the main job. Until the simulator exists it prints the resolved SITL config."""

from __future__ import annotations

import argparse

from mavnav.settings import ConfigError, describe


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from mavnav.cli import default_config_dir

    parser.add_argument("--config", default=str(default_config_dir() / "sitl.toml"))


def run(args: argparse.Namespace) -> int:
    from mavnav.config import load_config

    try:
        config = load_config(args.config)
    except ConfigError as exc:
        print(f"error: {exc}")
        return 1
    print(f"# {args.config}")
    print("\n".join(describe(config)))
    print("mavnav sitl: the simulator is not built yet (issue 6); this is the resolved config")
    return 0
