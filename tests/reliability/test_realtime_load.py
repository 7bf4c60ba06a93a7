"""Wall-clock load on `mavnav sitl --realtime`.

In `make test`: a short quiet run (the mode works, ODOMETRY arrives at its rate on the wall clock)
and the proof that the limits catch a stalled loop (30 ms in every link read) — both robust on a
loaded machine. The limits themselves (0 samples lost, ODOMETRY ≥ 29 Hz, loop latency p99 ≤ 2 ms)
under each load are `make soak` tests: they need the cores the bridge would have on a vehicle
(figures and the machine's load in benchmarks/RELIABILITY.md, from benchmarks/realtime_load.py).
"""

import math

import pytest

from mavnav.sitl.devices.timer_line import EVENT_BUFFER
from tests.reliability.realtime_load import CASES, LIMITS, failures, realtime_load


def test_realtime_sitl_runs_on_the_wall_clock(tmp_path):
    r = realtime_load(tmp_path, "quiet", 4.0)
    assert r["odometry_hz"] >= 25.0                           # measured at the fake autopilot, wall clock
    assert r["imu_latched"] > 0.5 * 819.2 * 4.0 and r["imu_read"] > 0.5 * r["imu_latched"]
    assert math.isfinite(r["horizontal_rms_m"]) and r["horizontal_rms_m"] < 3.0
    assert 0.0 < r["bridge_cpu_pct"] < 100.0


def test_a_30_ms_stall_in_every_link_read_breaks_the_limits(tmp_path):
    """What the stepped clock could never show: the same bridge, stalling 30 ms per link read."""
    r = realtime_load(tmp_path, "quiet", 4.0, stall_ms=30.0)
    broken = failures(r)
    # every link read (HEARTBEAT at least once a second) holds the loop 30 ms: ~25 samples each
    assert any("lost" in f for f in broken) and r["imu_lost"] > 100
    # the stall shows in the worst loop latency, as far as the line can tell: like the kernel's gpiod
    # event buffer the fake keeps the newest 16 edges, so a 30 ms stall reads as ≈ 15 periods (18 ms)
    # late; whether it also reaches the p99 depends on how many link reads there are
    assert r["latency_max_us"] > (EVENT_BUFFER - 2) * 1220 and r["latency_max_us"] > 5 * LIMITS["latency_p99_us"]


@pytest.mark.soak
@pytest.mark.parametrize("case", CASES)
def test_limits_hold_under_load(tmp_path, case):
    r = realtime_load(tmp_path, case, 10.0, rt_priority=10)      # as on a vehicle: mavnav run --rt-priority 10
    assert failures(r) == [], r
