"""SITL: 3-axis magnetometer fusion against heading fusion, model bias, allan-density, per scenario.

Both runs of a (scenario, seed) see the same simulated sensors; only ``mag_fusion`` differs, so
the ratio is the fusion's. The simulated compass has no hard-iron bias (``realistic`` adds a
throttle-proportional motor field), so the heading fusion's assumption of a bias-free compass
is exact there except in ``realistic``.

    python benchmarks/mag_fusion.py [--seeds 2] [--out benchmarks/mag_fusion.md]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from accuracy_sim import run_once  # noqa: E402
from report import emit, header  # noqa: E402

from mavnav.config import load_preset  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = ("rest", "rest-thesis", "hover", "box", "circle", "gps-outage", "realistic")
KEYS = (("horiz_rms", "horiz m"), ("rp_rms", "roll/pitch °"), ("yaw_rms", "yaw °"), ("nees_att", "NEES att"))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    params = load_preset(REPO / "config" / "noise" / "allan-density.toml", 819.2)
    start = time.time()
    lines = []
    for name in SCENARIOS:
        runs = {mode: [run_once(name, seed, "bias", params, True, True, mag_fusion=mode)
                       for seed in range(1, args.seeds + 1)] for mode in ("heading", "3axis")}
        cells = []
        for key, _ in KEYS:
            h, t = (float(np.mean([r[key] for r in runs[m]])) for m in ("heading", "3axis"))
            cells.append(f"{h:.2f} | {t:.2f}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    command = f"python benchmarks/mag_fusion.py --seeds {args.seeds}" + (
        f" --out {args.out.resolve().relative_to(REPO)}" if args.out else "")
    out = header("Magnetometer fusion: heading vs 3-axis (SITL, model bias)", command,
                 f"; {2 * args.seeds * len(SCENARIOS)} runs in {(time.time() - start) / 60:.1f} min")
    out += [__doc__.split("\n\n")[1].replace("\n", " "), "",
            "Mean over seeds; each cell heading | 3axis.", "",
            "| scenario | " + " | ".join(f"{label} heading | {label} 3axis" for _, label in KEYS) + " |",
            "|---|" + "---|" * (2 * len(KEYS)), *lines]
    return emit(out, args.out)


if __name__ == "__main__":
    sys.exit(main())
