"""``mavnav sitl --realtime``: the simulated vehicle on the wall clock, so a stall is a stall.

The world (truth, sensor models, fake devices) and the fake autopilot run in their own thread on
``time.monotonic_ns`` (:class:`mavnav.drivers.clock.MonotonicClock`); the bridge runs on its own
event loop on the same clock, in the calling thread, and reads each IMU sample on the fake
ADIS16407's DIO1 data-ready line (a fake gpiod request), exactly as ``mavnav run`` reads the chip.
Nothing is stepped: if the bridge's loop stalls, the fake latches its next samples anyway and
counts the ones overwritten unread (``world.imu.unread``), and ODOMETRY is late at the receiver.

The IMU samples (truth and error models) are computed before the run starts and the world's
thread only latches them on time, so the simulator's own cost does not blur the bridge's timing.
Measured here for the load tests and benchmarks: the loop latency (from the oldest pending
data-ready edge's stamp to the callback that reads it, µs, as the Navigator measures it on a
real chip too), the bridge thread's CPU time, and the errors versus truth
(sampled at 10 Hz in the world's thread, so they cost the bridge nothing).
"""

from __future__ import annotations

import threading
from array import array

from mavnav.bridge.loop import EventLoop, RealWaiter
from mavnav.bridge.runner import Navigator
from mavnav.config import Config
from mavnav.drivers.clock import MonotonicClock, thread_cpu_us
from mavnav.sitl.runner import ErrorLog, SimulatedVehicle, SitlOptions, sample_errors


class RealtimeSitl(SimulatedVehicle):
    """The same parts as :class:`mavnav.sitl.runner.SitlRun`, on real time in two threads."""

    def __init__(self, config: Config, options: SitlOptions, out=print) -> None:
        super().__init__(config, options, MonotonicClock(), data_ready=True)
        c = config
        self.world_loop = EventLoop(self.clock, RealWaiter(self.clock))
        self._imu_period_us = 1e6 / self.world.imu_model.errors.rate_hz
        self._imu_samples = self._precompute_imu(self.duration_s + 1.0)
        self.world.restart_time()
        t0 = self.clock.now_us()
        self.world_loop.every(self._imu_period_us, self._latch_imu, t0, priority=1)
        self.world_loop.every(1e6 / self.world.gps_model.errors.rate_hz, self.world.update_gps, t0, priority=1)
        self.world_loop.every(10_000, self.world.update_sonar, t0, priority=1)
        if self.autopilot is not None:
            self.autopilot.attach(self.world_loop)
        self.errors = ErrorLog()
        self.world_loop.every(100_000, lambda: sample_errors(self.bridge.ekf, self.world, self.errors), priority=8)
        self.loop = EventLoop(self.clock, RealWaiter(self.clock))
        self.navigator = Navigator(self.bridge, self.loop, self.imu, self.gps, self.sonar, c.imu.sample_rate_hz,
                                   c.mavlink.status_rate_hz, 1.0 if options.status else 0.0, out)
        self.latency_us = self.navigator.latency_log = array("q")   # oldest pending edge → its callback
        self.bridge_cpu_us = 0
        self.wall_us = 0

    def _precompute_imu(self, seconds: float) -> list:
        """(gyro, accel, mag, pressure) for every IMU sample of the run, computed before it.

        The world is open loop (the truth does not depend on the estimate), so the costly part of
        a sample — the trajectory and the error models, ≈ 0.2 ms in Python — is done ahead, and the
        world's thread only latches on time (≈ 0.03 ms), as a chip on its own clock would."""
        n = int(seconds * 1e6 / self._imu_period_us) + 1
        out = []
        for k in range(n):
            truth = self.trajectory.state(k * self._imu_period_us / 1e6)
            gyro, accel, mag, pressure = self.world.imu_model.sample(truth)
            out.append((tuple(map(float, gyro)), tuple(map(float, accel)), tuple(map(float, mag)), float(pressure)))
        return out

    def _latch_imu(self) -> None:
        k = min(len(self._imu_samples) - 1, round(self.world.t_s() * 1e6 / self._imu_period_us))
        self.world.imu.latch(*self._imu_samples[k], 30.0, 5.0)   # the sonar computes its own truth

    def run(self) -> dict[str, tuple[float, float]]:
        start = self.clock.now_us()
        end = start + round(self.duration_s * 1e6)
        world = threading.Thread(target=self.world_loop.run, kwargs={"until_us": end + 50_000}, name="sitl-world",
                                 daemon=True)
        world.start()
        cpu0 = thread_cpu_us()
        try:
            self.loop.run(until_us=end)
        finally:
            self.bridge_cpu_us = thread_cpu_us() - cpu0
            self.wall_us = self.clock.now_us() - start
            self.world_loop.stop()
            world.join(5.0)
        return self.errors.table()

def timing_summary(sim: RealtimeSitl) -> str:
    """One line: samples lost by the fake's count, loop latency, the bridge thread's CPU share."""
    lat = sorted(sim.latency_us) or [0]
    p99 = lat[min(len(lat) - 1, round(0.99 * (len(lat) - 1)))]
    fake = sim.world.imu
    return (f"IMU: {fake.latched} latched, {fake.unread} lost (by the fake's count); loop latency p99 "
            f"{p99 / 1000:.2f} ms, worst {lat[-1] / 1000:.2f} ms; bridge thread "
            f"{100 * sim.bridge_cpu_us / max(1, sim.wall_us):.1f} % of one core")
