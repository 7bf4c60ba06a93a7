"""Real-flight benchmark: every shared log, models thesis and bias, against the log's own EKF.

For each log in ../shared/data (PX4 ULog, ArduPilot DataFlash): import it (``mavnav import``),
replay it through the bridge (``mavnav replay``) with each model, and compare our ODOMETRY with
the autopilot's EKF in the same file (``mavnav compare --align start``: the position offset at
the first common time removed, attitude in the IMU frame). A log that the importer refuses, or
warns about (an IMU too slow for the motion), says so in its row. The yardstick is the
autopilot's own second estimate against its EKF where the log has one (ArduPilot's DCM, AHR2,
against XKF1's Euler angles, both in the trimmed body frame); the PX4 logs here carry only one
EKF2 instance.

The noise settings are the config's preset (``--preset``, default the config's own), never tuned
on the log being scored.

    python benchmarks/reallogs.py [--config config/sitl.toml] [--preset NAME] [--out benchmarks/reallogs.md]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from report import emit, header  # noqa: E402

from mavnav.config import load_config  # noqa: E402
from mavnav.logs.compare import differences, estimate_track, reference_track  # noqa: E402
from mavnav.logs.importers import import_log  # noqa: E402
from mavnav.logs.replay import replay  # noqa: E402
from mavnav.logs.tlog import read_tlog  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
DATA = REPO.parent / "shared" / "data"
MODELS = ("thesis", "bias")
QUANTITIES = ("horizontal position m", "down position m", "velocity m/s", "roll/pitch deg", "yaw deg")
TARGETS = {   # issue 15: RMS goals for model bias
    "uob-2023-07-06_10-12-18.bin": {"horizontal position m": 1.0, "roll/pitch deg": 1.5, "yaw deg": 5.0,
                                    "resets": 0},
    "sample_log_small.ulg": {"horizontal position m": 0.5, "roll/pitch deg": 0.5, "yaw deg": 3.0},
}


BEFORE = [   # measured at 8d67346 (before issue 15) with `mavnav import/replay/compare --align start`
    "Before issue 15 (commit 8d67346, old importer: GPS fused at its log stamp, no accuracies): uob bias "
    "59.2 m horizontal RMS (240 m max), roll/pitch 7.3°, yaw 7.4°, 6 GPS-timeout resets; thesis 36.2 m, 5.6°, 3.1°. "
    "sample_log_small bias 0.67 m, 0.34°, yaw 16.0°. esc_status_log bias 228 m, no warning.",
]


def logs() -> list[Path]:
    return sorted([*DATA.glob("ardupilot/*.bin"), *DATA.glob("px4/*.ulg")])


def resets(path: Path) -> tuple[int, list[str]]:
    """The largest ODOMETRY reset_counter of our run and the STATUSTEXTs that mention a reset."""
    counter, texts = 0, []
    for _, m in read_tlog(path):
        kind = m.get_type()
        if kind == "ODOMETRY" and m.get_srcComponent() in (191, 197):
            counter = max(counter, m.reset_counter)
        elif kind == "STATUSTEXT" and "reset" in m.text.lower():
            texts.append(m.text)
    return counter, texts


def yardstick(src: Path) -> dict[str, float] | None:
    """RMS (roll/pitch, yaw) of the autopilot's second estimate against its EKF, deg; None if none."""
    if src.suffix != ".bin":
        return None
    from mavnav.logs.dataflash_import import ekf_euler, second_estimate

    t2, a2 = second_estimate(src)
    t1, a1 = ekf_euler(src)
    if len(t2) < 2 or len(t1) < 2:
        return None
    a1, a2 = np.unwrap(np.array(a1), axis=0), np.array(a2)
    keep = (np.array(t2) >= t1[0]) & (np.array(t2) <= t1[-1])
    t = np.array(t2)[keep]
    ref = np.column_stack([np.interp(t, t1, a1[:, k]) for k in range(3)])
    d = (a2[keep] - ref + np.pi) % (2 * np.pi) - np.pi
    rp = np.degrees(np.max(np.abs(d[:, :2]), axis=1))
    return {"roll/pitch deg": float(np.sqrt(np.mean(rp ** 2))),
            "yaw deg": float(np.sqrt(np.mean(np.degrees(d[:, 2]) ** 2)))}


def magnetometer_heading_gap(src: Path) -> float | None:
    """RMS of (the log's own tilt-compensated magnetometer heading − its EKF's yaw), deg, with the
    EKF's attitude for the tilt and its declination (PX4 EKF2_MAG_DECL): how far a heading-only
    magnetometer fusion can be from that EKF on this log. PX4 logs only; None otherwise."""
    if src.suffix != ".ulg":
        return None
    from pyulog import ULog

    from mavnav.estimator.measurements.mag_yaw import yaw_from_magnetometer
    from mavnav.estimator.quaternion import euler_from_quat
    from mavnav.logs.ulog_import import ekf2_saved_mag_bias

    ulog = ULog(str(src))
    topics = {d.name: d.data for d in ulog.data_list if d.multi_id == 0}
    att, mag = topics.get("vehicle_attitude"), topics.get("vehicle_magnetometer")
    if att is None or mag is None or "magnetometer_ga[0]" not in mag:
        return None
    decl = np.radians(float(ulog.initial_parameters.get("EKF2_MAG_DECL", 0.0)))
    bias = ekf2_saved_mag_bias(ulog)      # as ekf2 (and our importer) correct the field
    q = np.column_stack([att[f"q[{k}]"] for k in range(4)])
    gaps = []
    for k, t in enumerate(mag["timestamp"]):
        roll, pitch, yaw = euler_from_quat(q[min(np.searchsorted(att["timestamp"], t), len(q) - 1)])
        field = np.array([mag[f"magnetometer_ga[{j}]"][k] for j in range(3)]) - bias
        gaps.append((yaw_from_magnetometer(field, roll, pitch, decl) - yaw + np.pi) % (2 * np.pi) - np.pi)
    return float(np.degrees(np.sqrt(np.mean(np.square(gaps)))))


def gyro_yaw_gap(src: Path) -> float | None:
    """RMS of (the yaw dead-reckoned from the log's own gyros, sensor_combined, from its EKF's first
    attitude − that EKF's yaw), deg: how far the EKF's yaw wanders from what the gyros alone say
    (an EKF that carries a gyro bias learnt before the log drifts away from them). PX4 logs only."""
    if src.suffix != ".ulg":
        return None
    from pyulog import ULog

    from mavnav.estimator.quaternion import delta_quat, quat_multiply, yaw_from_quat

    topics = {d.name: d.data for d in ULog(str(src), ["vehicle_attitude", "sensor_combined"]).data_list
              if d.multi_id == 0}
    att, imu = topics.get("vehicle_attitude"), topics.get("sensor_combined")
    if att is None or imu is None or len(imu["timestamp"]) < 2:
        return None
    t_att, q_ref = att["timestamp"], np.column_stack([att[f"q[{k}]"] for k in range(4)])
    t_imu, gyro = imu["timestamp"], np.column_stack([imu[f"gyro_rad[{k}]"] for k in range(3)])
    start = int(np.searchsorted(t_imu, t_att[0]))
    q, gaps = q_ref[0].astype(float), []
    for k in range(max(start, 1), len(t_imu)):
        q = quat_multiply(q, delta_quat(gyro[k] * (t_imu[k] - t_imu[k - 1]) * 1e-6))
        ref = q_ref[min(np.searchsorted(t_att, t_imu[k]), len(q_ref) - 1)]
        gaps.append((yaw_from_quat(q) - yaw_from_quat(ref) + np.pi) % (2 * np.pi) - np.pi)
    return float(np.degrees(np.sqrt(np.mean(np.square(gaps))))) if gaps else None


def gps_gap(imported: Path) -> float | None:
    """RMS horizontal distance (m) between the log's own GPS fixes and its EKF's position at their
    valid times, the offset at the first fix removed: how closely the EKF itself follows GPS."""
    from mavnav.estimator.geodesy import GeoOrigin, geodetic_to_ned

    fixes, ref = [], []
    for _, m in read_tlog(imported):
        kind = m.get_type()
        if kind == "GPS_RAW_INT" and m.fix_type >= 3:
            fixes.append((m.time_usec / 1e6, m.lat / 1e7, m.lon / 1e7, m.alt_ellipsoid / 1000))
        elif kind == "LOCAL_POSITION_NED" and m.get_srcComponent() == 1:
            ref.append((m.time_boot_ms / 1e3, m.x, m.y))
    if len(fixes) < 2 or len(ref) < 2:
        return None
    fixes, ref = np.array(fixes), np.array(ref)
    fixes = fixes[(fixes[:, 0] >= ref[0, 0]) & (fixes[:, 0] <= ref[-1, 0])]
    if len(fixes) < 2:
        return None
    origin = GeoOrigin(*fixes[0, 1:4])
    ne = np.array([geodetic_to_ned(origin, *f[1:4])[:2] for f in fixes])
    d = ne - np.column_stack([np.interp(fixes[:, 0], ref[:, 0], ref[:, k]) for k in (1, 2)])
    d -= d[0]
    return float(np.sqrt(np.mean(np.sum(d ** 2, axis=1))))


def score(config, src: Path, work: Path) -> dict:
    """Import, replay with each model, compare: one dict per log."""
    row: dict = {"log": src.name, "models": {}}
    imported = work / f"{src.stem}.tlog"
    try:
        result = import_log(src, imported)
    except ValueError as exc:
        row["refused"] = str(exc)
        return row
    row["warnings"], row["imu_hz"] = result.warnings, result.imu_rate_hz
    try:
        reference_track(imported)
    except ValueError:
        row["refused"] = "no reference estimate or no IMU in the log: nothing to score"
        return row
    for model in MODELS:
        cfg = replace(config, estimator=replace(config.estimator, model=model))
        out = work / f"{src.stem}-{model}.tlog"
        warnings = replay(cfg, imported, out).warnings
        try:
            table, _ = differences(estimate_track(out), reference_track(imported), "start")
        except ValueError:
            row["models"][model] = {"error": "no estimate: the filter never started (no GPS fix to align on)"
                                    if "GPS_RAW_INT" not in result.counts else "no estimate"}
            continue
        counter, texts = resets(out)
        row["models"][model] = {**{k: table[k][0] for k in QUANTITIES}, "max horizontal": table[QUANTITIES[0]][1],
                                "resets": counter, "reset texts": texts, "warnings": warnings}
    row["yardstick"] = yardstick(src)
    row["mag gap"] = magnetometer_heading_gap(src)
    row["gyro gap"] = gyro_yaw_gap(src)
    row["gps gap"] = gps_gap(imported)
    return row


def verdict(name: str, values: dict) -> str:
    goals = TARGETS.get(name)
    if not goals or "error" in values:
        return ""
    missed = [k for k, v in goals.items() if not values[k] <= v]
    return "all targets met" if not missed else "missed: " + ", ".join(missed)


def markdown(rows: list[dict], command: str, preset: str, given: bool = False) -> list[str]:
    lines = header("Real flights: our estimate against the autopilot's EKF", command)
    source = "given with --preset" if given else "the config's"
    lines += [f"Noise preset: `{preset}` ({source}; not tuned on these logs). RMS over the common span, "
              "position offset at the first common time removed, attitude in the IMU frame. "
              "`resets`: our ODOMETRY reset_counter at the end.", "",
              "Yardsticks: ArduPilot's DCM (AHR2) against its EKF3; and how far each log's EKF is from the log's "
              "own sensors: its GPS fixes (horizontal, offset removed) and, for PX4, its tilt-compensated "
              "magnetometer heading with EKF2's own declination (and EKF2's saved bias EKF2_MAGBIAS_*, as ekf2 "
              "applies it), and its gyros (yaw dead-reckoned from the EKF's first attitude). A filter fed only "
              "those sensors cannot be expected nearer to that EKF than they are. EKF2 on sample_log_small "
              "entered the log with a gyro z bias of 0.078 rad/s (estimator_sensor_bias) that the log's three "
              "gyros (+0.4° over the log) and its magnetometer (heading constant ±1°) contradict: its yaw turns "
              "12° while they say the vehicle did not, so its yaw target (≤ 3°) is out of reach of any filter "
              "fed this log. Magnetometer: the config's `estimator.mag_fusion` (heading; 3axis is an option, "
              "benchmarks/mag_fusion.md).", "",
              "| log | IMU Hz | model | horizontal m | (max) | down m | velocity m/s | roll/pitch ° | yaw ° | resets "
              "| targets (bias) |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    notes = []
    for row in rows:
        if "refused" in row:
            lines.append(f"| {row['log']} | — | — | refused: {row['refused']} ||||||||")
            continue
        hz = f"{row['imu_hz']:.1f}" if row.get("imu_hz") else "—"
        for model, v in row["models"].items():
            if "error" in v:
                lines.append(f"| {row['log']} | {hz} | {model} | error: {v['error']} ||||||||")
                continue
            cells = " | ".join(f"{v[k]:.2f}" if k != QUANTITIES[0] else f"{v[k]:.2f} | {v['max horizontal']:.1f}"
                               for k in QUANTITIES)
            lines.append(f"| {row['log']} | {hz} | {model} | {cells} | {v['resets']} | "
                         f"{verdict(row['log'], v) if model == 'bias' else ''} |")
        y = row.get("yardstick")
        if y:
            lines.append(f"| {row['log']} | | autopilot's 2nd estimate (DCM) | | | | | {y['roll/pitch deg']:.2f} | "
                         f"{y['yaw deg']:.2f} | | yardstick |")
        if row.get("gps gap") is not None or row.get("mag gap") is not None:
            g, m = row.get("gps gap"), row.get("mag gap")
            lines.append(f"| {row['log']} | | the log's own GPS and magnetometer heading | "
                         f"{'' if g is None else f'{g:.2f}'} | | | | | {'' if m is None else f'{m:.2f}'} | | "
                         "yardstick: how far its EKF is from its own sensors |")
        if row.get("gyro gap") is not None:
            lines.append(f"| {row['log']} | | the log's own gyros (yaw dead-reckoned from its EKF's first attitude) "
                         f"| | | | | | {row['gyro gap']:.2f} | | yardstick: how far its EKF's yaw wanders from "
                         "its gyros |")
        for w in row.get("warnings", []):
            notes.append(f"- {row['log']}: warning from the importer: {w}")
        for model, v in row["models"].items():
            notes += [f"- {row['log']}, {model}: warning from the replay: {w}" for w in v.get("warnings", [])]
    lines += ["", *notes] if notes else []
    return [*lines, "", *BEFORE]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, default=REPO / "config" / "sitl.toml")
    parser.add_argument("--preset")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    if not DATA.is_dir():
        print(f"{DATA} is absent", file=sys.stderr)
        return 1
    config = load_config(args.config)
    if args.preset:
        config = replace(config, estimator=replace(config.estimator, preset=args.preset))
    with tempfile.TemporaryDirectory() as tmp:
        rows = [score(config, src, Path(tmp)) for src in logs()]
    command = "python benchmarks/reallogs.py" + (f" --preset {args.preset}" if args.preset else "") + \
        (f" --out {args.out.resolve().relative_to(REPO) if args.out.resolve().is_relative_to(REPO) else args.out}"
         if args.out else "")
    return emit(markdown(rows, command, config.estimator.preset, bool(args.preset)), args.out)


if __name__ == "__main__":
    sys.exit(main())
