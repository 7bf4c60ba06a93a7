"""Box flight (5 m in sonar range, 15 m above it) per seed: down RMS, and DISTANCE_SENSOR above range.

Each seed runs the user's command, ``mavnav sitl --scenario box --speedup max --seed N --gcs ''``
(plus ``--quiet --record``), and reads the error table it prints. The record then says what the
autopilot was told: every DISTANCE_SENSOR we sent is matched with the truth height at its time
(LOCAL_POSITION_NED from component 1, 10 Hz, interpolated), and one marked valid (signal_quality ≠ 1 and
current_distance inside min…max, the test both autopilots apply) while the vehicle was at or
above the sonar's maximum is counted. STATUSTEXTs give the height resets and stuck-sonar reports.

    python benchmarks/sonar_box.py [--seeds 1 2 3 4] [--out benchmarks/sonar_box.md]
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import numpy as np  # noqa: E402
from report import emit, header  # noqa: E402

from mavnav.logs.tlog import read_tlog  # noqa: E402

GOAL_DOWN_RMS_M = 0.3


def run_seed(seed: int, folder: Path) -> dict:
    record = folder / f"box-{seed}.tlog"
    command = [sys.executable, "-m", "mavnav", "sitl", "--scenario", "box", "--speedup", "max", "--seed", str(seed),
               "--gcs", "", "--quiet", "--record", str(record)]
    out = subprocess.run(command, capture_output=True, text=True, check=True, timeout=900).stdout
    down = re.search(r"\| down position m \| ([0-9.]+) \| ([0-9.]+) \|", out)
    truth_ms, truth_h, sent, texts = [], [], [], []
    for _, msg in read_tlog(record):
        kind = msg.get_type()
        if kind == "LOCAL_POSITION_NED" and msg.get_srcComponent() == 1:
            truth_ms.append(msg.time_boot_ms)
            truth_h.append(-msg.z)
        elif kind == "DISTANCE_SENSOR" and msg.get_srcComponent() == 191 and msg.id == 0:
            sent.append(msg)          # what went to the autopilot (id 1 is the driver's reading, record only)
        elif kind == "STATUSTEXT":
            texts.append(msg.text)
    above, valid_above = 0, []
    for m in sent:
        h = float(np.interp(m.time_boot_ms, truth_ms, truth_h))   # truth is kept at 10 Hz: interpolate
        if h * 100 >= m.max_distance:
            above += 1
            if m.signal_quality != 1 and m.min_distance <= m.current_distance <= m.max_distance:
                valid_above.append(f"{m.current_distance} cm at {h:.3f} m")
    return {"seed": seed, "down_rms": float(down.group(1)), "down_max": float(down.group(2)), "sent": len(sent),
            "above": above, "valid_above": len(valid_above), "which": "; ".join(valid_above) or "–",
            "resets": sum("height reset to sonar" in t for t in texts), "stuck": sum("stuck" in t for t in texts)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4])
    parser.add_argument("--out", type=Path, default=Path(__file__).with_name("sonar_box.md"))
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        rows = [run_seed(seed, Path(folder)) for seed in args.seeds]
    lines = header("Sonar out of range: box flight", "python benchmarks/sonar_box.py --seeds "
                   + " ".join(map(str, args.seeds)))
    lines += ["Per seed: `mavnav sitl --scenario box --speedup max --seed N --gcs ''` (model bias, preset",
              "allan-density, default config). Goal: down RMS ≤ 0.3 m and no DISTANCE_SENSOR marked valid at or",
              "above the sonar's range (7.65 m).", "",
              "| seed | down RMS m | down max m | DISTANCE_SENSOR sent | at/above range | valid at/above range "
              "| which (reading at truth height) | height resets to sonar | stuck reports |",
              "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['seed']} | {r['down_rms']:.3f} | {r['down_max']:.3f} | {r['sent']} | {r['above']} | "
                     f"{r['valid_above']} | {r['which']} | {r['resets']} | {r['stuck']} |")
    ok = all(r["down_rms"] <= GOAL_DOWN_RMS_M and r["valid_above"] == 0 for r in rows)
    lines += ["", f"Goal {'met' if ok else 'missed'} on every seed." if ok else "", ""]
    if not ok:
        lines[-2] = "Goal missed on: " + ", ".join(str(r["seed"]) for r in rows
                                                   if r["down_rms"] > GOAL_DOWN_RMS_M or r["valid_above"])
    return emit(lines, args.out)


if __name__ == "__main__":
    raise SystemExit(main())
