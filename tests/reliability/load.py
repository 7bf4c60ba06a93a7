"""Load and soak on SITL: a UDP flood at the GCS port at real time, and an hour at max speed."""

from __future__ import annotations

import os
import resource
import time

import numpy as np

from mavnav.config import load_config
from mavnav.sitl.runner import SitlOptions, SitlRun
from tests.mavnav.bridge.harness import config_copy
from tests.reliability.realtime_load import realtime_load


def rss_mb() -> float:
    with open(f"/proc/{os.getpid()}/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 1e6


def flood(tmp, seconds: float = 10.0) -> dict:
    """``mavnav sitl --realtime`` with 10 000 MAVLink messages/s sent to its GCS port from another
    process (tests/reliability/realtime_load.py): wall clock, so a loop that falls behind shows."""
    r = realtime_load(tmp, "flood", seconds)
    return {"sent": r["sent"], "rate_sent": r["sent"] / seconds, "imu_read": r["imu_read"],
            "imu_expected": round(seconds * 819.2), "imu_lost": r["imu_lost"], "overruns": r["world_overruns"],
            "odometry_hz": r["odometry_hz"], "messages_in": r["messages_in"]}


def soak(tmp, sim_seconds: float = 3600.0, every_s: float = 60.0) -> dict:
    """``sim_seconds`` at max speed; RSS, rates and P sampled every ``every_s`` of simulated time."""
    config = load_config(config_copy(tmp))
    sim = SitlRun(config, SitlOptions("rest", sim_seconds, 0.0, 4, gcs="", status=False, keep_messages=False))
    samples = []
    last = {"odom": 0, "imu": 0}

    def sample():
        ekf = sim.bridge.ekf
        P = ekf.P
        spd = bool(np.array_equal(P, P.T)) and bool(np.all(np.linalg.eigvalsh(P) > 0))
        odom = sim.autopilot.counts.get("ODOMETRY", 0)
        imu = sim.bridge.pipeline.stats.imu
        samples.append({"t": sim.world.t_s(), "rss_mb": rss_mb(), "odom_hz": (odom - last["odom"]) / every_s,
                        "imu_hz": (imu - last["imu"]) / every_s, "spd": spd})
        last.update(odom=odom, imu=imu)

    sim.loop.every(every_s * 1e6, sample, sim.clock.now_us() + round(every_s * 1e6), priority=9)
    t0 = time.monotonic()
    try:
        sim.run()
    finally:
        sim.close()
    rss = [s["rss_mb"] for s in samples[1:]]
    return {"wall_s": time.monotonic() - t0, "samples": samples, "rss_growth_mb": max(rss) - min(rss),
            "odom_hz": [round(s["odom_hz"], 2) for s in samples[1:]], "all_spd": all(s["spd"] for s in samples),
            "imu_hz": [round(s["imu_hz"], 1) for s in samples[1:]]}
