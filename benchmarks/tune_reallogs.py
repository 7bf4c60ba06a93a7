"""Tuning on the shared real logs, each preset tested on the logs it did not see.

Imports ../shared/data's ArduPilot and PX4 logs, runs ``mavnav tune`` on the ArduPilot flight
(holdout: the PX4 logs) and on the PX4 hop (holdout: the ArduPilot flight and the other PX4 log),
writes the two presets into config/noise/ and the tables, with wall-clock times, to
benchmarks/tune.md. A third run times the 8-parameter fit (per-axis IMU noise) on the ArduPilot log.
Both fits start from PX4 ekf2's published defaults and fit the accelerometer's measured-vibration
scale with the fixed σ; a last table replays every preset on both flights, each tuned preset's
holdout marked.

    python benchmarks/tune_reallogs.py [--workers 2] [--max-points 400] [--no-timing] [--out benchmarks/tune.md]
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(ROOT))
from report import emit, header  # noqa: E402

from mavnav.cli import main as mavnav  # noqa: E402
from mavnav.logs.importers import import_log  # noqa: E402

DATA = ROOT.parent / "shared" / "data"
LOGS = {"ap": "ardupilot/uob-2023-07-06_10-12-18.bin", "px4": "px4/sample_log_small.ulg",
        "px4esc": "px4/esc_status_log.ulg"}
# Fitted: the accelerometer's noise as a floor (a density) plus a scale on its measured vibration
# (estimator/vibration.py), the scale being what should carry from one vehicle to another; the
# gyro's; GPS (floored, below) and the baro. The heading σ is held at the published 0.3 rad:
# fitted as white noise it falls to 0.01-0.05 rad and the yaw against the reference gets worse on
# both flights (tune.md, round 1). Fitting Q alone (round 3) drives the fixed σ to ~0.
PARAMS = "EKF_ACC_*,EKF_GYR_*,EKF_GPS_*,EKF_BARO_SIG,EKF_VIBE_ACC"
# starting point: PX4 ekf2's published defaults (config/noise/ekf2-defaults.toml), not a log's
START = "ekf2-defaults"
# ArduPilot floors its GPS R at EK3_POSNE_M_NSE (0.5 m): fixes agree to cm with each other while
# their error wanders by metres, and a white-noise fit would believe the cm (README, "Tuning")
FLOOR = "EKF_GPS_XY_SIG=0.5:,EKF_GPS_Z_SIG=0.5:"
RUNS = (  # (title, training, holdout, preset written, extra arguments)
    ("ArduPilot flight → PX4 logs", ["ap"], ["px4", "px4esc"], "tuned-arducopter", ["--bounds", FLOOR]),
    ("PX4 hop → ArduPilot flight and PX4 flight", ["px4"], ["ap", "px4esc"], "tuned-px4", ["--bounds", FLOOR]),
    ("ArduPilot flight, 8 parameters (per axis), timing", ["ap"], [], "",
     ["--params", "EKF_ACC_*,EKF_GYR_*,EKF_GPS_V_SIG,EKF_MAG_SIG", "--per-axis", "--preset", "allan-density"]),
)


def tune(paths: dict[str, Path], run, workers: int, max_points: int, tmp: Path) -> tuple[str, float, list[str]]:
    title, train, holdout, preset, extra = run
    out = ROOT / "config" / "noise" / f"{preset}.toml" if preset else tmp / "timing.toml"
    args = ["tune", *(str(paths[k]) for k in train), *(a for k in holdout for a in ("--holdout", str(paths[k]))),
            "--workers", str(workers), "--max-points", str(max_points), "-o", str(out),
            "--cache", str(tmp / f"{preset or 'timing'}.jsonl")]
    if "--params" not in extra:
        args += ["--params", PARAMS]
    if "--preset" not in extra:
        args += ["--preset", START]
    args += extra
    sources = "; ".join(f"{k}.tlog = mavnav import ../shared/data/{LOGS[k]}" for k in train + holdout)
    notes = ["--note", f"Logs: {sources}", "--note", "Made by python benchmarks/tune_reallogs.py; results in "
             "benchmarks/tune.md"]
    text = io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(text):
        code = mavnav(args + notes)
    wall = time.perf_counter() - t0
    if code:
        raise SystemExit(f"{title}: mavnav tune failed")
    shown = " ".join(a if not a.startswith("/") else Path(a).name for a in args)
    return text.getvalue().split("\nwrote ")[0], wall, [f"mavnav {shown}"]


# the cross table: every preset on every log, untuned ones and each tuned one with its role
TABLE_PRESETS = (("allan-density", {}, "default (the config's)"),
                 ("ekf2-defaults", {}, "published PX4 ekf2 defaults"),
                 ("ekf3-defaults", {}, "published ArduPilot EKF3 copter defaults"),
                 ("ekf2-defaults", {"EKF_VIBE_ACC": 1.0}, "ekf2 defaults + measured vibration ×1"),
                 ("tuned-arducopter", {}, "tuned on ap"),
                 ("tuned-px4", {}, "tuned on px4"))
TABLE_LOGS = ("ap", "px4")
COLUMNS = ("horiz RMS m", "down RMS m", "vel RMS m/s", "roll/pitch RMS deg", "yaw RMS deg")


def cross_table(paths: dict[str, Path], workers: int, tmp: Path) -> list[str]:
    """Markdown rows: each preset (with its changes) replayed on each log, gate on, by `mavnav batch`."""
    rows = ["| log | preset | role | " + " | ".join(COLUMNS) + " |", "|---|---|---|" + "---|" * len(COLUMNS)]
    results = {}
    for k, (preset, changes, _) in enumerate(TABLE_PRESETS):
        out = tmp / f"cross{k}.csv"
        sets = [a for name, value in changes.items() for a in ("--set", f"{name}={value}")]
        with contextlib.redirect_stdout(io.StringIO()):
            code = mavnav(["batch", "replay", *(str(paths[key]) for key in TABLE_LOGS), "--preset", preset,
                           "--workers", str(workers), "-o", str(out), *sets])
        if code:
            raise SystemExit(f"batch replay {preset} failed")
        with out.open(newline="") as f:
            for row in csv.DictReader(f):
                results[(Path(row["log"]).stem, k)] = row
    for key in TABLE_LOGS:
        for k, (preset, changes, what) in enumerate(TABLE_PRESETS):
            row = results[(key, k)]
            trained = {"tuned-arducopter": "ap", "tuned-px4": "px4"}.get(preset)
            role = what if trained is None else ("training" if trained == key else "**holdout**")
            shown = preset + "".join(f" {n}={v:g}" for n, v in changes.items())
            rows.append(f"| {key}.tlog | {shown} | {role} | " + " | ".join(f"{float(row[c]):.3f}" for c in COLUMNS)
                        + " |")
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--max-points", type=int, default=400)
    parser.add_argument("--out", type=Path)
    parser.add_argument("--no-timing", action="store_true", help="skip the third (timing) run")
    args = parser.parse_args()
    if not DATA.is_dir():
        print(f"error: {DATA} is absent", file=sys.stderr)
        return 1
    lines = header("Tuning on the shared real logs (`mavnav tune`)",
                   f"python benchmarks/tune_reallogs.py --workers {args.workers} --max-points {args.max_points}"
                   + (" --no-timing" if args.no_timing else ""))
    lines += [
        "Each preset is fitted on its training log(s) by maximising the innovation log-likelihood "
        "(README, \"Tuning from flight logs\") and scored on every log, its holdouts included, against that log's "
        "reference (the autopilot's own EKF, `mavnav compare --align start`), before (the starting preset "
        f"`{START}`) → after (tuned); the last table has the config's default `allan-density` too. Logs "
        "imported with `mavnav import`; the PX4 esc log's IMU is logged at 8.6 Hz, too slow to propagate "
        "in flight (../shared/data/README.md): it is a holdout for "
        "honesty, not a fair test.", ""]
    with tempfile.TemporaryDirectory(prefix="mavnav-tune-") as tmp_name:
        tmp = Path(tmp_name)
        paths = {}
        for key, rel in LOGS.items():
            paths[key] = tmp / f"{key}.tlog"
            import_log(DATA / rel, paths[key])
        for run in RUNS[:2] if args.no_timing else RUNS:
            report, wall, command = tune(paths, run, args.workers, args.max_points, tmp)
            lines += [f"## {run[0]}", "", f"`{command[0]}`  ", f"Wall clock: {wall / 60:.1f} min "
                      f"({args.workers} workers)" + (f"; preset `config/noise/{run[3]}.toml`" if run[3] else ""),
                      "", report, ""]
            print(f"{run[0]}: {wall / 60:.1f} min", file=sys.stderr)
        lines += ["## Every preset on both flights (gate on, as the filter runs)", "",
                  f"`mavnav batch replay ap.tlog px4.tlog --preset P [--set …] --workers {args.workers}`", ""]
        lines += cross_table(paths, args.workers, tmp) + [""]
    return emit(lines, args.out)


if __name__ == "__main__":
    sys.exit(main())
