"""Load and soak on SITL: a UDP flood at the GCS port at real time, and an hour at max speed."""

from __future__ import annotations

import os
import resource
import socket
import threading
import time

import numpy as np

from mavnav.config import load_config
from mavnav.sitl.runner import SitlOptions, SitlRun
from tests.mavnav.bridge.harness import config_copy


def rss_mb() -> float:
    with open(f"/proc/{os.getpid()}/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 1e6


def flood(tmp, seconds: float = 10.0, rate: int = 10_000) -> dict:
    """SITL at real time with a GCS link; ``rate`` MAVLink messages/s sent to its port (127.0.0.1)."""
    from pymavlink.dialects.v20 import common as mavlink2

    config = load_config(config_copy(tmp))
    sim = SitlRun(config, SitlOptions("hover", seconds, 1.0, 3, gcs="udpout:127.0.0.1:9", status=False))
    gcs_link = sim.links[1]
    target = gcs_link.local_address
    mav = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    frames = [mav.heartbeat_encode(6, 8, 0, 0, 4).pack(mav),
              mav.param_request_read_encode(1, 191, b"EKF_SONAR_SIG", -1).pack(mav),
              mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(mav)]
    sent = [0]
    stop = threading.Event()

    def sender():
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        t0 = time.monotonic()
        while not stop.is_set() and time.monotonic() - t0 < seconds + 1:
            due = int((time.monotonic() - t0) * rate)
            while sent[0] < due:
                s.sendto(frames[sent[0] % 3], target)
                sent[0] += 1
            time.sleep(0.001)
        s.close()

    thread = threading.Thread(target=sender, daemon=True)
    thread.start()
    try:
        sim.run()
    finally:
        stop.set()
        thread.join()
        sim.close()
    odom = [m.time_usec for m in sim.autopilot.of("ODOMETRY")]
    steady = [t for t in odom if t >= odom[0] + 1_000_000]
    return {"sent": sent[0], "rate_sent": sent[0] / seconds, "imu_read": sim.bridge.pipeline.stats.imu,
            "imu_expected": round(seconds * 819.2), "imu_lost": sim.imu.stats.lost,
            "imu_repeated": sim.imu.stats.repeated, "overruns": sim.loop.overruns,
            "odometry_hz": (len(steady) - 1) / ((steady[-1] - steady[0]) / 1e6),
            "messages_in": sim.bridge.stats.messages_in}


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
