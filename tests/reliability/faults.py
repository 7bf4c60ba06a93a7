"""Fault injection on a SITL run: timed actions on the loop, then what the bridge said and did."""

from __future__ import annotations

from dataclasses import dataclass

from mavnav.config import load_config
from mavnav.sitl.runner import SitlOptions, SitlRun
from tests.mavnav.bridge.harness import config_copy, joined_texts


@dataclass
class FaultRun:
    sim: SitlRun
    table: dict
    texts: list[str]
    heartbeats: list[tuple[int, int]]    # (arrival µs, system_status)
    odometry: list


def run_with_faults(tmp_path, scenario: str, seconds: float, actions=(), seed: int = 7, wrap=None) -> FaultRun:
    """``actions``: (scenario time s, callable(sim)); ``wrap(sim)`` may patch the run before it starts."""
    config = load_config(config_copy(tmp_path))
    sim = SitlRun(config, SitlOptions(scenario, seconds, 0.0, seed, gcs="", status=False))
    start = sim.clock.now_us()
    for t_s, action in actions:
        sim.loop.every(1e15, lambda action=action: action(sim), start + round(t_s * 1e6), priority=0)
    if wrap is not None:
        wrap(sim)
    try:
        table = sim.run()
        sim.autopilot.pump()
    finally:
        sim.close()
    ap = sim.autopilot
    texts = joined_texts(ap.of("STATUSTEXT"))
    heartbeats = [(t, m.system_status) for t, m in ap.received
                  if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 191]
    return FaultRun(sim, table, texts, heartbeats, ap.of("ODOMETRY"))


# -- the fault catalogue (tests/reliability/test_faults.py and benchmarks/reliability.py) --------------
def unplug_gps(sim) -> None:
    sim.gps_link.unplugged = True
    sim.world.gps.power_cycle()          # the receiver lost power too: 9600 bd again


def replug_gps(sim) -> None:
    sim.gps_link.unplugged = False
    sim.replugged_us = sim.clock.now_us()


def keep_fixes(sim) -> None:
    sim.gps_fixes = []
    on_gps = sim.bridge.on_gps
    sim.bridge.on_gps = lambda fix: (sim.gps_fixes.append(fix), on_gps(fix))


def gps_recovery_s(sim) -> float:
    return (min(f.rx_t_us for f in sim.gps_fixes if f.rx_t_us > sim.replugged_us) - sim.replugged_us) / 1e6


def pull_imu(sim) -> None:
    sim.world.imu.disconnected = True


def reconnect_imu(sim) -> None:
    sim.world.imu.disconnected = False


def flaky_i2c(sim) -> None:
    sim.world.sonar.fail_probability = 0.10


def gps_jump(sim) -> None:
    sim.original_error = original = sim.world.gps_model.error

    def shifted():
        err, vel = original()
        err = err.copy()
        err[0] += 50.0
        return err, vel
    sim.world.gps_model.error = shifted


def gps_jump_end(sim) -> None:
    sim.world.gps_model.error = sim.original_error


def imu_skips(sim) -> None:
    """Every 50th sample is latched twice (one lost) and every 70th not at all (a repeat read)."""
    latch = sim.world.latch_imu
    count = [0]

    def odd_latch():
        count[0] += 1
        if count[0] % 70 == 0:
            return
        latch()
        if count[0] % 50 == 0:
            latch()
    sim.loop._timers = [(t, p, s, e, per, odd_latch if cb == latch else cb) for t, p, s, e, per, cb in sim.loop._timers]


def poison_nan(sim) -> None:
    import dataclasses
    import math
    import random

    rng = random.Random(1)
    read = sim.navigator.imu.read

    def bad_read():
        s = read()
        if s is not None and rng.random() < 0.01:
            field_name = rng.choice(["gyro_rad_s", "accel_m_s2", "mag_gauss"])
            vec = list(getattr(s, field_name))
            vec[rng.randrange(3)] = math.nan
            s = dataclasses.replace(s, **{field_name: tuple(vec)})
        return s
    sim.navigator.imu.read = bad_read
    on_gps, on_range = sim.bridge.on_gps, sim.bridge.on_range
    sim.bridge.on_gps = lambda fix: on_gps(dataclasses.replace(fix, lat_deg=math.nan) if rng.random() < 0.1 else fix)
    sim.bridge.on_range = lambda r: on_range(dataclasses.replace(r, range_m=math.nan) if rng.random() < 0.1 else r)


def clock_jitter(sim) -> None:
    import dataclasses
    import random

    read = sim.navigator.imu.read
    rng = random.Random(2)

    def jittered():
        s = read()
        return None if s is None else dataclasses.replace(s, t_us=s.t_us + rng.randint(-2000, 2000))
    sim.navigator.imu.read = jittered


def imu_shock(start_s: float, seconds: float):
    """A wrap: from scenario time ``start_s`` for ``seconds``, the IMU shakes beyond its range (a
    loose mount, a prop strike): gyro ±800 °/s and accelerometer ±30 g at 173 Hz with a second
    harmonic. The vibration itself averages out (the vehicle does not move), but the chip clips
    its uneven peaks, so the readings carry a large bias for as long as it lasts."""
    import math

    def wrap(sim) -> None:
        latch = sim.world.imu.latch

        def shaken(gyro, accel, *rest):
            t = sim.world.t_s()
            if start_s <= t < start_s + seconds:
                w = math.sin(2 * math.pi * 173 * t) + 0.6 * math.sin(4 * math.pi * 173 * t + 0.7)
                u = math.sin(2 * math.pi * 173 * t + 1.1) + 0.6 * math.sin(4 * math.pi * 173 * t + 2.0)
                g, a = math.radians(800.0) * w, 30 * 9.80665 * u
                gyro = (gyro[0] + g, gyro[1] + 0.7 * g, gyro[2] + 0.4 * g)
                accel = (accel[0] + 0.5 * a, accel[1] + 0.5 * a, accel[2] + a)
            latch(gyro, accel, *rest)
        sim.world.imu.latch = shaken
    return wrap


# name: (scenario, seconds, [(t_s, action)], wrap)
CATALOG = {
    "none (baseline)": ("hover", 20.0, [], None),
    "GPS port closed 6-10 s and reopened": ("hover", 20.0, [(6.0, unplug_gps), (10.0, replug_gps)], keep_fixes),
    "GPS silent 20 s (gps-outage scenario)": ("gps-outage", 60.0, [], None),
    "IMU repeated and lost samples": ("hover", 20.0, [], imu_skips),
    "SPI words all 0xFFFF for 1 s": ("hover", 20.0, [(5.0, pull_imu), (6.0, reconnect_imu)], None),
    "I2C errors at 10 % of cycles": ("hover", 20.0, [(0.0, flaky_i2c)], None),
    "50 m GPS jump for 3 s": ("hover", 20.0, [(6.0, gps_jump), (9.0, gps_jump_end)], None),
    "NaN in sensor fields (1 % IMU, 10 % GPS/sonar)": ("hover", 20.0, [], poison_nan),
    "IMU timestamp jitter ±2 ms": ("hover", 20.0, [], clock_jitter),
}
