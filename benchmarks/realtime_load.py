"""Wall-clock load figures for benchmarks/RELIABILITY.md: `mavnav sitl --realtime` under load.

    python benchmarks/realtime_load.py [--seconds 10] [--rt-priority 10] [--into benchmarks/RELIABILITY.md]

Runs tests/reliability/realtime_load.py's cases (quiet, a 10 000 msg/s UDP flood from another
process, a TCP ground station that never reads, an autopilot pty that is never drained) and the
same quiet run with a 30 ms sleep in every link read, against the limits: 0 IMU samples lost (the
fake's own count), ODOMETRY ≥ 29 Hz at the receiver, loop latency p99 ≤ 2 ms. Each case runs
under the normal scheduler and, when ``--rt-priority`` is not 0 and the kernel allows it, with
the bridge's loop thread under SCHED_FIFO (``mavnav run --rt-priority``). With ``--into`` the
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


def runs_at(seconds: float, rt_priority: int) -> list[dict]:
    def one(case, **kw):
        return realtime_load(Path(tempfile.mkdtemp()), case, seconds, rt_priority=rt_priority, **kw)
    runs = [one(case) for case in CASES]
    runs.append(one("flood", replace=NO_FORWARD))
    runs[-1]["case"] = "flood, mavlink.forward = false"
    runs.append(one("quiet", stall_ms=30.0))
    return runs


def section(seconds: float, rt_priority: int) -> list[str]:
    load0 = os.getloadavg()
    runs = runs_at(seconds, 0)
    if rt_priority:
        runs += runs_at(seconds, rt_priority)
    load1 = os.getloadavg()
    top = header("x", f"python benchmarks/realtime_load.py --seconds {seconds:g} --rt-priority {rt_priority}")
    lines = [BEGIN, "## Load in real time (`mavnav sitl --realtime`)", "", top[2], top[3], top[4], "",
             f"Load average of the machine (2 cores, shared) before / after: {load0[0]:.1f} / {load1[0]:.1f}.", "",
             f"Limits: {LIMITS['imu_lost']} IMU samples lost, ODOMETRY ≥ {LIMITS['odometry_hz']:g} Hz at the "
             f"receiver, loop latency p99 ≤ {LIMITS['latency_p99_us'] / 1000:g} ms.", "",
             "| case | loop thread | IMU latched | lost (fake's count) | loop latency p50 / p99 / worst ms | "
             "ODOMETRY at the receiver | bridge CPU (fake chip out) | link drops out / frames over budget in | "
             "verdict |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in runs:
        name = r["case"] + (f", {r['stall_ms']:g} ms stall in every link read" if r["stall_ms"] else "")
        if r["case"].startswith("flood"):
            name += f" ({r['sent']} sent, {r['messages_in']} decoded)"
        sched = f"SCHED_FIFO {r['rt_priority']}" if r["rt_priority"] else "normal"
        broken = failures(r)
        lines.append(f"| {name} | {sched} | {r['imu_latched']} | {r['imu_lost']} | "
                     f"{r['latency_p50_us'] / 1000:.2f} / {r['latency_p99_us'] / 1000:.2f} / "
                     f"{r['latency_max_us'] / 1000:.1f} | {r['odometry_hz']:.1f} Hz | {r['bridge_cpu_pct']:.1f} % | "
                     f"{r['drops']} / {r['over_budget']} | {'pass' if not broken else 'FAIL: ' + ', '.join(broken)} |")
    lines += ["", "The fake ADIS16407 runs free on the chip's schedule (no simulator thread latches it), so a "
              "lost sample is one the bridge read too late; the loop latency is from the data-ready edge, "
              "as far as a 16-event gpiod buffer can tell (≈ 19 ms at most). The bridge CPU is its thread's, "
              "less the fake SPI chip's frames (booked by the fake); the rest of the simulator runs in "
              "another thread (sharing the GIL: under SCHED_FIFO it runs one priority below the bridge).", END]
    return lines


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--rt-priority", type=int, default=10, help="0: the normal scheduler only")
    parser.add_argument("--into", type=Path)
    args = parser.parse_args()
    text = "\n".join(section(args.seconds, args.rt_priority))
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
