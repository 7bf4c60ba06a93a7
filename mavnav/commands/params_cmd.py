"""``mavnav params``: the parameter schema a ground station sees (name, unit, default, bounds)."""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--markdown", action="store_true", help="as a Markdown table")


def run(args: argparse.Namespace) -> int:
    from mavnav.bridge.bridge import BridgeOptions, output_specs
    from mavnav.estimator.params import param_schema

    specs = list(param_schema()) + output_specs(BridgeOptions())
    if args.markdown:
        print("| index | name | unit | default | min | max | description |\n|---|---|---|---|---|---|---|")
        for i, s in enumerate(specs):
            print(f"| {i} | {s.name} | {s.unit} | {s.default:g} | {s.min:g} | {s.max:g} | {s.doc} |")
        return 0
    for i, s in enumerate(specs):
        print(f"{i:2d} {s.name:16s} {s.default:<10.4g} [{s.min:g}, {s.max:g}] {s.unit:14s} {s.doc}")
    return 0
