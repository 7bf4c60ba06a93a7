"""Replay speed: simulated seconds replayed per wall second for an 819.2 Hz record.

Records a SITL run (``--scenario``, ``--seconds``) with ``mavnav sitl --record``, then times
``mavnav.logs.replay.replay`` over it (the estimator, the bridge's outputs and the .tlog writer
included) and checks the replay is bit-identical to the live run. Goal (issue 16): ≥ 200× real time.
A fourth replay runs under cProfile and its largest own-time entries are listed. ``--compiled``:
the same record is also replayed with ``estimator.compiled = on`` (numba), alternating with the
numpy replays, and both rows are shown (the record is made with the numpy path).

    python benchmarks/replay_speed.py [--scenario box] [--seconds 60] [--compiled] [--out benchmarks/replay_speed.md]
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from report import emit, header  # noqa: E402

from mavnav.config import load_config  # noqa: E402
from mavnav.logs.replay import replay  # noqa: E402
from mavnav.logs.tlog import read_tlog  # noqa: E402
from mavnav.sitl.runner import SitlOptions, SitlRun  # noqa: E402
from tests.mavnav.bridge.harness import config_copy  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="box")
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--compiled", action="store_true", help="also replay with estimator.compiled = on")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    tmp = Path(tempfile.mkdtemp())
    config = load_config(config_copy(tmp))
    live = tmp / "live.tlog"
    sim = SitlRun(config, SitlOptions(args.scenario, args.seconds, 0.0, 1, gcs="", status=False, record=str(live)))
    sim.run()
    sim.close()
    paths = {"numpy": config}
    if args.compiled:
        paths["compiled"] = replace(config, estimator=replace(config.estimator, compiled="on"))
    runs = {name: [] for name in paths}
    for k in range(3):       # the paths alternate, so a change of load moves both
        for name, cfg in paths.items():
            t0 = time.perf_counter()
            result = replay(cfg, live, tmp / f"{name}{k}.tlog")
            runs[name].append(time.perf_counter() - t0)
    profiler = cProfile.Profile()
    profiler.runcall(replay, config, live, tmp / "profiled.tlog")
    stats = pstats.Stats(profiler).stats
    total = sum(entry[2] for entry in stats.values())
    top = sorted(stats.items(), key=lambda item: -item[1][2])[:8]

    def odometry(path):
        return [bytes(m.get_msgbuf()[10:]) for _, m in read_tlog(path)
                if m.get_type() == "ODOMETRY" and m.get_srcComponent() == 191]

    rows = []
    for name in paths:
        wall = min(runs[name])
        speed = args.seconds / wall
        identical = odometry(live) == odometry(tmp / f"{name}0.tlog")
        rows.append(f"| {args.scenario} {args.seconds:g} s at 819.2 Hz | {name} | {result.imu} | "
                    f"{live.stat().st_size / 1e6:.1f} | {wall:.2f} | {speed:.1f} | "
                    f"≥ 200 ({'met' if speed >= 200 else 'missed'}) | {identical} |")
    lines = header("Replay speed", f"python benchmarks/replay_speed.py --scenario {args.scenario} "
                   f"--seconds {args.seconds:g}{' --compiled' if args.compiled else ''}") + [
        "| record | predict | IMU samples | size MB | replay s (best of 3) | × real time | goal | bit-identical |",
        "|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        "The record is made with the numpy predict; `bit-identical` compares the replay's ODOMETRY payloads with "
        "the live run's (the compiled path is promised only 1e-12 agreement, float32 outputs usually hide it).",
        "",
        f"Load average (1, 5, 15 min) after the runs: {', '.join(f'{v:.2f}' for v in os.getloadavg())} "
        "(2 cores, shared).",
        "",
        "Largest own time under cProfile (the profiler inflates small calls):",
        "",
        "| function | calls | own s | share |",
        "|---|---|---|---|",
        *[f"| {Path(f).parent.name}/{Path(f).name}:{line} {name} | {st[1]} | {st[2]:.3f} | {st[2] / total:.0%} |"
          for (f, line, name), st in top],
        "",
        "HIGHRES_IMU records are decoded 4096 at a time with numpy (mavnav/logs/imu_records.py); each sample then "
        "goes through the bridge and the pipeline one by one as in the live run (checks, the delta-angle front end; "
        "model bias predicts at 204.8 Hz), and at 30 + 50 Hz ODOMETRY and ATTITUDE_QUATERNION are built and written.",
    ]
    return emit(lines, args.out)


if __name__ == "__main__":
    sys.exit(main())
