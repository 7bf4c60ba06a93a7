"""The scenario runner behind ``mavnav sitl``: simulated world → fake devices → the real drivers,
pipeline, estimator and bridge → MAVLink over a real pty (fake autopilot) or a real autopilot link.

Errors versus truth are sampled at 10 Hz, each in its own local frame: the estimate's NED
(origin on the ground below its first fix) against the truth's NED (origin on the ground below
the true start), as the thesis compared its rest test with p = [0, 0, −0.70]. A local frame is
what ODOMETRY carries, so the GPS error at the first fix (a constant offset of the origin) is
not an error of the estimate; the GPS error's drift after it is.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field

import numpy as np

from drivers.adis16407 import Adis16407
from drivers.clock import SteppedClock
from drivers.ls20031 import Ls20031
from drivers.mb1242 import Mb1242
from estimator.geodesy import GeoOrigin
from estimator.quaternion import euler_from_quat, wrap_pi
from mavnav.app import build_bridge
from mavnav.config import Config
from mavnav.loop import EventLoop, SteppedWaiter
from mavnav.magnetic import EarthField
from mavnav.mavlink.links import open_link
from mavnav.runner import Navigator
from sitl.autopilot import FakeAutopilot
from sitl.devices.ls20031 import FakeSerialLink
from sitl.trajectory import GPS_OUTAGES, scenario
from sitl.world import GEOID_SEPARATION_M, World

SIM_EPOCH_US = 1_000_000_000      # the simulated clock starts at 1000 s (any boot time will do)
MAGNETIC_EPOCH_YEAR = 2026.0      # fixed, so runs are bit-identical whatever the date


@dataclass
class SitlOptions:
    scenario: str = "box"
    duration_s: float = 0.0
    speedup: float = 0.0
    seed: int = 1
    gcs: str = ""
    autopilot: str = ""           # empty: the fake autopilot on a pty
    status: bool = True
    record: str = ""              # .tlog: sensors, outputs and the truth (as component 1's reference)


@dataclass
class ErrorLog:
    t_s: list = field(default_factory=list)
    pos_ned: list = field(default_factory=list)    # estimate − truth, truth NED, m
    vel_ned: list = field(default_factory=list)
    att_rpy: list = field(default_factory=list)    # rad

    def table(self, skip_s: float = 0.0) -> dict[str, tuple[float, float]]:
        """{quantity: (RMS, max)} after ``skip_s`` seconds."""
        t = np.array(self.t_s)
        keep = t >= skip_s
        if not keep.any():
            return {}
        p, v, a = (np.array(x)[keep] for x in (self.pos_ned, self.vel_ned, self.att_rpy))
        horiz = np.hypot(p[:, 0], p[:, 1])
        rows = {"horizontal position m": horiz, "down position m": np.abs(p[:, 2]),
                "velocity m/s": np.linalg.norm(v, axis=1),
                "roll/pitch deg": np.degrees(np.max(np.abs(a[:, :2]), axis=1)),
                "yaw deg": np.degrees(np.abs(a[:, 2]))}
        return {k: (float(np.sqrt(np.mean(x ** 2))), float(np.max(x))) for k, x in rows.items()}


class SitlRun:
    def __init__(self, config: Config, options: SitlOptions, out=print) -> None:
        self.config, self.options, self._out = config, options, out
        self.clock = SteppedClock(SIM_EPOCH_US)
        self.trajectory = scenario(options.scenario)
        s = config.sitl
        self.truth_origin = GeoOrigin(s.start_lat_deg, s.start_lon_deg, s.start_alt_m + GEOID_SEPARATION_M)
        earth = EarthField()
        field_at = earth.at(s.start_lat_deg, s.start_lon_deg, s.start_alt_m, MAGNETIC_EPOCH_YEAR)
        self.world = World(self.clock, self.trajectory, self.truth_origin, field_at.field_ned_gauss, options.seed,
                           GPS_OUTAGES.get(options.scenario))
        self.autopilot = None if options.autopilot else FakeAutopilot(self.clock)
        urls = [options.autopilot or self.autopilot.url] + ([options.gcs] if options.gcs else [])
        self.links = [open_link(u) for u in urls]

        def declination(lat, lon, alt):
            return earth.at(lat, lon, alt, MAGNETIC_EPOCH_YEAR).declination_rad

        self.bridge = build_bridge(config, self.clock, self.links, declination)
        c = config
        self.imu = Adis16407(self.world.imu, self.clock, c.imu.gyro_range_dps)
        self.imu.start()                         # PROD_ID, reset (the stepped clock advances 300 ms), config
        self.gps_link = FakeSerialLink(self.world.gps)
        self.gps = Ls20031(self.gps_link, self.clock, c.gps.baud, c.gps.boot_bauds, c.gps.rate_hz,
                           c.gps.sentences == "GGA+RMC", c.gps.latency_ms, c.gps.ack_timeout_s, c.gps.ack_retries)
        self.sonar = Mb1242(self.world.sonar, self.clock, c.sonar.address, c.sonar.ranging_time_ms,
                            c.sonar.min_range_m, c.sonar.max_range_m)
        self.world = self._restart_world_clock()
        self.loop = EventLoop(self.clock, SteppedWaiter(self.clock, options.speedup))
        self.world.attach(self.loop)
        self.navigator = Navigator(self.bridge, self.loop, self.imu, self.gps, self.sonar, c.imu.sample_rate_hz,
                                   c.mavlink.status_rate_hz, 0.0)
        if self.autopilot is not None:
            self.autopilot.attach(self.loop)
        self.recorder = None
        if options.record:
            from mavnav.recorder import Recorder

            self.recorder = Recorder(self.bridge, options.record, self.clock)
        self.errors = ErrorLog()
        self.loop.every(100_000, self._sample_errors, priority=8)
        if options.status:
            self.loop.every(1_000_000, self._status, self.clock.now_us() + 1_000_000, priority=9)

    def _restart_world_clock(self) -> World:
        self.world._t0_us = self.clock.now_us()  # scenario time 0 = when the drivers are ready
        return self.world

    @property
    def duration_s(self) -> float:
        return self.options.duration_s or self.trajectory.duration_s

    def _sample_errors(self) -> None:
        ekf = self.bridge.ekf
        truth = self.world.truth()
        if self.recorder is not None:
            self.recorder.truth(self.clock.now_us(), truth.pos_ned, truth.vel_ned, truth.quat, truth.gyro_frd)
        if not ekf.initialized:
            return
        pos = ekf.position_ned
        est = euler_from_quat(ekf.quaternion)
        tru = euler_from_quat(truth.quat)
        log = self.errors
        log.t_s.append(truth.t_s)
        log.pos_ned.append(pos - truth.pos_ned)
        log.vel_ned.append(ekf.velocity_ned - truth.vel_ned)
        log.att_rpy.append([wrap_pi(float(e - t)) for e, t in zip(est, tru, strict=True)])

    def _status(self) -> None:
        if not self.errors.t_s:
            line = f"t={self.world.t_s():6.1f}s aligning / waiting for GPS"
        else:
            p = self.errors.pos_ned[-1]
            line = (f"t={self.world.t_s():6.1f}s err horiz {math.hypot(p[0], p[1]):5.2f} m down {abs(p[2]):5.2f} m "
                    f"yaw {math.degrees(abs(self.errors.att_rpy[-1][2])):5.1f} deg | "
                    + self.navigator.status_line(with_time=False))
        end = "\r" if sys.stdout.isatty() else "\n"
        self._out(line + " " * 4, end=end) if self._out is print else self._out(line)

    def run(self) -> dict[str, tuple[float, float]]:
        self.loop.run(until_us=self.clock.now_us() + round(self.duration_s * 1e6))
        return self.errors.table()

    def close(self) -> None:
        if self.recorder is not None:
            self.recorder.close()
        self.gps.close()
        for link in self.links:
            link.close()
        if self.autopilot is not None:
            self.autopilot.close()
