"""``mavnav import LOG -o OUT.tlog``: a PX4 ULog, an ArduPilot DataFlash log or a raw NMEA capture
(``.nmea``, or a ``.log`` of ``$`` lines) into our .tlog."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("log", type=Path)
    parser.add_argument("-o", "--output", type=Path, required=True)


def run(args: argparse.Namespace) -> int:
    from mavnav.logs.importers import import_log

    try:
        result = import_log(args.log, args.output)
    except (OSError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    for warning in result.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    for note in result.notes:
        print(f"note: {note}", file=sys.stderr)
    rate = f" (IMU {result.imu_rate_hz:.1f} Hz)" if result.imu_rate_hz else ""
    print(f"{args.log} → {args.output}{rate}: " + ", ".join(f"{n} {k}" for k, n in sorted(result.counts.items())))
    return 0
