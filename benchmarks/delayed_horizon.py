"""Delayed-horizon fusion against the measurement-shift form, same runs side by side.

Model bias, the allan-density preset, the accuracy benchmark's simulator (benchmarks/accuracy_sim.py:
GPS 100 ms late, 150 ms in ``realistic``); for each scenario and seed both forms of delay
compensation run on the same sensor samples, alternated, and their errors against the truth and
CPU time (``time.process_time``, the filter and pipeline only) are reported, the CPU as the
horizon's ratio to the shift form in the same run.

    python benchmarks/delayed_horizon.py [--seeds 2] [--scenarios hover box ...] [--out benchmarks/delayed_horizon.md]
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

NOISE = Path(__file__).resolve().parents[1] / "config" / "noise"
FORMS = {"shift": False, "horizon": True}
KEYS = ("horiz_rms", "down_rms", "vel_rms", "rp_rms", "yaw_rms", "nees_pos", "nees_vel", "nees_att")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--scenarios", nargs="*", default=["hover", "box", "circle", "realistic"])
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    params = load_preset(NOISE / "allan-density.toml", 819.2)
    rows, cpu = {}, {form: 0.0 for form in FORMS}
    for name in args.scenarios:
        for seed in range(1, args.seeds + 1):
            for form, horizon in FORMS.items():
                t0 = time.process_time()
                r = run_once(name, seed, "bias", params, update_attitude=True, gate=True, delayed_horizon=horizon)
                cpu[form] += time.process_time() - t0
                rows.setdefault((name, form), []).append(r)
    lines = header("Delayed horizon vs measurement shift (model bias, SITL accuracy simulator)",
                   f"python benchmarks/delayed_horizon.py --seeds {args.seeds} --scenarios {' '.join(args.scenarios)}")
    lines += ["| scenario | form | horiz RMS m | down RMS m | vel RMS m/s | roll/pitch RMS ° | yaw RMS ° "
              "| NEES pos | NEES vel | NEES att |", "|---|---|---|---|---|---|---|---|---|---|"]
    for (name, form), runs in rows.items():
        mean = [float(np.mean([r[k] for r in runs])) for k in KEYS]
        lines.append(f"| {name} | {form} | " + " | ".join(f"{v:.3f}" if i < 5 else f"{v:.2f}"
                                                          for i, v in enumerate(mean)) + " |")
    lines += ["", f"Means over seeds 1–{args.seeds}. CPU for all runs: shift {cpu['shift']:.1f} s, horizon "
              f"{cpu['horizon']:.1f} s, ratio {cpu['horizon'] / cpu['shift']:.2f}× (same run, alternated)."]
    return emit(lines, args.out)


if __name__ == "__main__":
    sys.exit(main())
