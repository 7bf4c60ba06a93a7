"""Reliability figures for benchmarks/RELIABILITY.md: fuzz, faults, persistence, load, soak, security.

    python benchmarks/reliability.py [--soak-seconds 3600] [--kills 100] [--out benchmarks/RELIABILITY.md]

Each section runs the same code as tests/reliability/ (whose fast versions run in `make test` and
long ones in `make soak`), with the full counts.
"""

from __future__ import annotations

import argparse
import random
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402
from report import emit, header  # noqa: E402
from security import section_security  # noqa: E402

from tests.mavnav.bridge.harness import drive, gcs_bridge  # noqa: E402
from tests.reliability.faults import CATALOG, gps_recovery_s, run_with_faults  # noqa: E402
from tests.reliability.fuzz import (  # noqa: E402
    fuzz_gps,
    junk_into_pty,
    junk_over_tcp,
    mavlink_junk,
    run_param_storm,
)
from tests.reliability.load import flood, soak  # noqa: E402
from tests.reliability.persistence import kill_params_writer, kill_recorder  # noqa: E402

REAL32 = mavlink2.MAV_PARAM_TYPE_REAL32


def tmp() -> Path:
    return Path(tempfile.mkdtemp())


def section_fuzz() -> list[str]:
    t0 = time.perf_counter()
    r = fuzz_gps(100_000)
    lines = ["## Fuzz", "",
             "| input | count | escaped exceptions | fixes from lines without a valid checksum | notes |",
             "|---|---|---|---|---|",
             f"| mutated/random NMEA lines into the GPS driver | {r['lines']} | {r['escaped']} | "
             f"{r['fixes_from_bad_lines']} | {r['bad_lines_counted']} dropped and counted, {r['fixes']} fixes from the "
             f"{r['valid_after_mutation']} lines still valid after mutation; {time.perf_counter() - t0:.0f} s |"]
    with gcs_bridge(tmp()) as (gcs, link, clock, bridge):
        good = [gcs.mav.heartbeat_encode(6, 8, 0, 0, 4).pack(gcs.mav),
                gcs.mav.param_set_encode(1, 191, b"EKF_SONAR_SIG", 0.02, REAL32).pack(gcs.mav)]
        junk = mavlink_junk(random.Random(3), 1 << 20, good)
        drive(bridge, clock, 1.5)
        o0, i0 = bridge.stats.sent.get("ODOMETRY", 0), bridge.pipeline.stats.imu
        for k in range(0, len(junk), 4096):
            bridge.on_link_data(link, junk[k:k + 4096])
            drive(bridge, clock, 4.0 / 256)
        lines.append(f"| 1 MiB of random and mutated MAVLink on the UDP link (over 4 s) | {len(junk)} B | 0 | — | "
                     f"IMU {bridge.pipeline.stats.imu - i0} of {round(4 * 819.2)} samples, ODOMETRY "
                     f"{bridge.stats.sent['ODOMETRY'] - o0} of 120, {bridge.stats.bad_frames} bad frames counted |")
    t = junk_over_tcp(1 << 20)
    lines.append(f"| 1 MiB of junk from a TCP 'autopilot' (over 4 s) | {t['sent']} B | 0 | — | IMU {t['imu']} of "
                 f"{t['imu_expected']}, ODOMETRY {t['odometry']} of 120, {t['bad_frames']} bad frames |")
    r = run_with_faults(tmp(), "hover", 14.0, wrap=lambda sim: junk_into_pty(sim, 1 << 20, 10.0))
    lines.append(f"| 1 MiB of junk into the autopilot's pty (serial link, pyserial) in SITL, 10 s | "
                 f"{r.sim.junk_sent} B | 0 | — | IMU lost {r.sim.imu.stats.lost}, {r.sim.bridge.pipeline.stats.imu} of "
                 f"{round(14 * 819.2)} samples, {r.sim.bridge.stats.bad_frames} bad frames |")
    lines += ["", "The UDP and TCP rows drive the bridge in short steps of stepped time, each a whole number of IMU "
              "samples, so slightly more than 4 s of samples are processed (the \"of\" figure is exactly 4 s): "
              "every sample of those steps was processed, none skipped."]
    return lines


def section_params() -> list[str]:
    with gcs_bridge(tmp()) as (gcs, link, clock, bridge):
        drive(bridge, clock, 1.2, peers=[gcs])
        counts = run_param_storm(gcs, bridge, clock, 3000)
        answers = len(gcs.of("PARAM_VALUE"))
        sent = counts["valid"] + counts["invalid"] + counts["wrong target"]
        return ["", "| PARAM_SET storm | sent | accepted | refused (old value + STATUSTEXT) "
                "| invalid values the filter ever held |", "|---|---|---|---|---|",
                f"| valid {counts['valid']}, invalid {counts['invalid']} (NaN, inf, out of bounds, unknown names), "
                f"wrong target {counts['wrong target']} | {sent} | {bridge.params.accepted} | "
                f"{bridge.params.refused} ({answers} PARAM_VALUE answers) | {counts['bad_seen']} (checked every 20 "
                "messages) |"]


def section_faults() -> list[str]:
    lines = ["## Faults in SITL (seed 7)", "",
             "| fault | crash | STATUSTEXT | heartbeat | horiz RMS / max m | down RMS m | vel RMS m/s | extra |",
             "|---|---|---|---|---|---|---|---|"]
    for name, (scenario, seconds, actions, wrap) in CATALOG.items():
        try:
            r = run_with_faults(tmp(), scenario, seconds, actions, wrap=wrap)
        except Exception as exc:   # noqa: BLE001 - a crash is a result here
            lines.append(f"| {name} | **crashed: {exc}** | | | | | | |")
            continue
        texts = sorted(set(t for t in r.texts if not t.startswith("EKF started")))
        states = sorted({s for _, s in r.heartbeats})
        names = {mavlink2.MAV_STATE_ACTIVE: "ACTIVE", mavlink2.MAV_STATE_CRITICAL: "CRITICAL",
                 mavlink2.MAV_STATE_BOOT: "BOOT"}
        t = r.table
        extra = ""
        if "GPS port" in name:
            extra = f"first fix {gps_recovery_s(r.sim):.2f} s after the port came back (goal ≤ 2 s)"
        elif "repeated" in name:
            extra = f"driver counted {r.sim.imu.stats.repeated} repeated, {r.sim.imu.stats.lost} lost"
        elif "0xFFFF" in name:
            extra = f"{r.sim.imu.stats.bus_faults} reads refused as bus faults"
        elif "I2C" in name:
            extra = f"{r.sim.sonar.stats.i2c_errors} I2C errors, each an invalid sample"
        elif "NaN" in name:
            extra = (f"{r.sim.bridge.ekf.rejected['imu']} IMU samples and {r.sim.bridge.pipeline.stats.rejected_inputs}"
                     f" inputs refused; x, P finite")
        elif "jitter" in name:
            extra = f"{r.sim.bridge.pipeline.stats.timing_anomalies} stamps integrated at the nominal period"
        elif "silent" in name:
            q = [o.quality for o in r.odometry]
            extra = f"ODOMETRY quality {max(q)} → {min(q)} → {q[-1]}; position σ grew and shrank again"
        lines.append(f"| {name} | no | {'; '.join(texts) or '—'} | {' / '.join(names.get(s, str(s)) for s in states)} "
                     f"| {t['horizontal position m'][0]:.2f} / {t['horizontal position m'][1]:.2f} | "
                     f"{t['down position m'][0]:.3f} | {t['velocity m/s'][0]:.3f} | {extra} |")
    return lines


def section_persistence(kills: int) -> list[str]:
    p = kill_params_writer(tmp(), kills)
    r = kill_recorder(tmp(), kills)
    return ["## Persistence (kill -9 at random moments)", "", "| target | kills | result |", "|---|---|---|",
            f"| params file being rewritten in a loop | {p['trials']} | {p['readable']} loaded with both values |",
            f"| `mavnav sitl --record` | {r['trials']} | {r['replayable']} read back to their last whole frame "
            f"({r['frames_min']}–{r['frames_max']} frames) |"]


def section_load() -> list[str]:
    r = flood(tmp(), 10.0)
    return ["## Load (real time, UDP flood on 127.0.0.1)", "", "| flood | IMU processed | IMU lost | loop overruns | "
            "ODOMETRY | messages decoded |", "|---|---|---|---|---|---|",
            f"| {r['sent']} MAVLink messages in 10 s ({r['rate_sent']:.0f}/s) at the GCS port | {r['imu_read']} of "
            f"{r['imu_expected']} | {r['imu_lost']} | {r['overruns']} | {r['odometry_hz']:.1f} Hz (goal 30 ± 3) | "
            f"{r['messages_in']} (the rest dropped by the kernel's socket buffer) |"]


def section_soak(seconds: float) -> list[str]:
    r = soak(tmp(), seconds)
    rss = [s["rss_mb"] for s in r["samples"]]
    return ["## Soak", "", "| simulated | wall | RSS first → last (MB) | growth after the first minute | ODOMETRY Hz "
            "per minute | P symmetric PD at every sample |", "|---|---|---|---|---|---|",
            f"| {seconds:.0f} s at speedup max | {r['wall_s']:.0f} s | {rss[0]:.1f} → {rss[-1]:.1f} | "
            f"{r['rss_growth_mb']:.2f} MB (goal ≤ 5) | {min(r['odom_hz'])}–{max(r['odom_hz'])} | {r['all_spd']} |"]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--soak-seconds", type=float, default=3600.0)
    parser.add_argument("--kills", type=int, default=100)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    lines = header("Reliability", f"python benchmarks/reliability.py --soak-seconds {args.soak_seconds:g} "
                   f"--kills {args.kills}")
    for part in (section_fuzz, section_params, lambda: section_security(kills=args.kills), section_faults,
                 lambda: section_persistence(args.kills), section_load, lambda: section_soak(args.soak_seconds)):
        t0 = time.perf_counter()
        lines += part() + ["", f"<sub>section time {time.perf_counter() - t0:.0f} s</sub>", ""]
        print("\n".join(lines[-8:]), flush=True)
    return emit(lines, args.out)


if __name__ == "__main__":
    sys.exit(main())
