"""Wall-clock load figures for benchmarks/RELIABILITY.md: `mavnav sitl --realtime` under load.

    python benchmarks/realtime_load.py [--seconds 10] [--into benchmarks/RELIABILITY.md]

Runs tests/reliability/realtime_load.py's cases (quiet, a 10 000 msg/s UDP flood from another
process, a TCP ground station that never reads, an autopilot pty that is never drained) and the
same quiet run with a 30 ms sleep in every link read, against the limits: 0 IMU samples lost (the
fake's own count), ODOMETRY ≥ 29 Hz at the receiver, loop latency p99 ≤ 2 ms. With ``--into`` the
section replaces its previous version in that file (between its markers) or is appended.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from report import header  # noqa: E402

from tests.reliability.realtime_load import CASES, LIMITS, failures, realtime_load  # noqa: E402

NO_FORWARD = {"[mavlink]\n": "[mavlink]\nforward = false\n"}
BEGIN, END = "<!-- realtime-load: begin -->", "<!-- realtime-load: end -->"


def section(seconds: float) -> list[str]:
    load0 = os.getloadavg()
    runs = [realtime_load(Path(tempfile.mkdtemp()), case, seconds) for case in CASES]
    runs.append(realtime_load(Path(tempfile.mkdtemp()), "flood", seconds, replace=NO_FORWARD))
    runs[-1]["case"] = "flood, mavlink.forward = false (nothing forwarded to the autopilot's pty)"
    runs.append(realtime_load(Path(tempfile.mkdtemp()), "quiet", seconds, stall_ms=30.0))
    load1 = os.getloadavg()
    top = header("x", f"python benchmarks/realtime_load.py --seconds {seconds:g}")
    lines = [BEGIN, "## Load in real time (`mavnav sitl --realtime`)", "", top[2], top[3], top[4], "",
             f"Load average of the machine (2 cores, shared) before / after: {load0[0]:.1f} / {load1[0]:.1f}.", "",
             f"Limits: {LIMITS['imu_lost']} IMU samples lost, ODOMETRY ≥ {LIMITS['odometry_hz']:g} Hz at the "
             f"receiver, loop latency p99 ≤ {LIMITS['latency_p99_us'] / 1000:g} ms.", "",
             "| case | IMU latched | lost (fake's count) | bunched (simulator late) | loop latency p50 / p99 / worst "
             "ms | ODOMETRY at the receiver | bridge thread CPU | link drops | verdict |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in runs:
        name = r["case"] + (f", {r['stall_ms']:g} ms stall in every link read" if r["stall_ms"] else "")
        if r["case"].startswith("flood"):
            name += f" ({r['sent']} sent, {r['messages_in']} decoded)"
        broken = failures(r)
        lines.append(f"| {name} | {r['imu_latched']} | {r['imu_lost']} | {r['imu_bunched']} | "
                     f"{r['latency_p50_us'] / 1000:.2f} / {r['latency_p99_us'] / 1000:.2f} / "
                     f"{r['latency_max_us'] / 1000:.1f} | {r['odometry_hz']:.1f} Hz | {r['bridge_cpu_pct']:.1f} % | "
                     f"{r['drops']} | {'pass' if not broken else 'FAIL: ' + ', '.join(broken)} |")
    lines += ["", "IMU latched is below 819.2 Hz × the run when the simulator's own thread was starved (it skips a "
              "period rather than bursting); a sample overwritten unread less than half a period after it was "
              "latched is booked to the simulator ('bunched'), not to the bridge.", END]
    return lines


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--into", type=Path)
    args = parser.parse_args()
    text = "\n".join(section(args.seconds))
    print(text)
    if args.into:
        old = args.into.read_text() if args.into.exists() else ""
        if BEGIN in old and END in old:
            new = old[:old.index(BEGIN)] + text + old[old.index(END) + len(END):]
        else:
            new = old.rstrip("\n") + "\n\n" + text + "\n"
        args.into.write_text(new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
