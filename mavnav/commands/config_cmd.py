"""``mavnav config check [FILE]``: validate a config and print it resolved, defaults included.
``mavnav config init DIR``: write editable copies of the shipped configs, presets and systemd unit."""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from mavnav.config import load_config, load_preset, preset_path
from mavnav.paths import PACKAGED_CONFIGS, find_config, packaged_config, packaged_config_dir
from mavnav.settings import ConfigError, describe

SHIPPED_FILES = (*PACKAGED_CONFIGS, "mavnav.service", "99-mavnav.rules")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", required=True)
    check = sub.add_parser("check", help="validate FILE and print the resolved config")
    check.add_argument("file", nargs="?", type=find_config, default=packaged_config("sitl.toml"),
                       help="a config file, or the name of a shipped one (default: the shipped sitl.toml)")
    init = sub.add_parser("init", help="write editable copies of the shipped configs into DIR")
    init.add_argument("dir", type=Path)
    init.add_argument("--force", action="store_true", help="overwrite files that exist")


def run(args: argparse.Namespace) -> int:
    return check(args.file) if args.action == "check" else init(args.dir, args.force)


def check(path: Path) -> int:
    from mavnav.bridge.app import build_bridge
    from mavnav.bridge.signing import SigningError
    from mavnav.config import params_path
    from mavnav.drivers.clock import SteppedClock

    try:
        config = load_config(path)
        params = load_preset(preset_path(config), config.imu.sample_rate_hz)
        # the same objects `run` and `sitl` build: the parameter file and signing key are checked as they
        # would be at start-up, with the same message (nothing is written)
        build_bridge(config, SteppedClock(0), [], params_file=params_path(config), persist=False)
    except (ConfigError, SigningError) as exc:
        print(f"error: {exc}")
        return 1
    print(f"# {path}: OK")
    print("\n".join(describe(config)))
    print(f"# noise preset {preset_path(config)} (per-sample sigma after conversion)")
    print("\n".join(f"preset.{line}" for line in describe(params)))
    return 0


def shipped_files() -> list[Path]:
    """Paths relative to the shipped config folder: the configs, the unit and every noise preset."""
    root = packaged_config_dir()
    presets = sorted(p.relative_to(root) for p in (root / "noise").glob("*.toml"))
    return [Path(name) for name in SHIPPED_FILES] + presets


def init(target: Path, force: bool) -> int:
    files = shipped_files()
    clashes = [target / f for f in files if (target / f).exists()]
    if clashes and not force:
        print(f"error: {clashes[0]} exists ({len(clashes)} of {len(files)} files do): nothing written; "
              f"--force overwrites")
        return 1
    root = packaged_config_dir()
    for rel in files:
        (target / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(root / rel, target / rel)
    print(f"wrote {len(files)} files to {target}: edit them, then `mavnav run --config {target / 'hardware.toml'}`")
    return 0
