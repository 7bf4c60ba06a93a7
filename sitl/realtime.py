"""``mavnav sitl --realtime``: the simulated vehicle on the wall clock, so a stall is a stall.

The fake ADIS16407 runs free on the chip's own clock (:meth:`FakeAdis16407.run_free`): no thread
latches its samples; at each SPI frame it works out from ``time.monotonic_ns`` which 819.2 Hz
sample is in its registers now, and its DIO1 line is a kernel timer on the same schedule
(:class:`mavnav.sitl.devices.timer_line.TimerLineRequest`). So the samples lost are counted by
the fake at the register level (latched, then overwritten unread) and nothing but the bridge
being late can lose one: not the GIL handing over to a simulator thread, not a late simulator.

The rest of the world — GPS fixes at 10 Hz, the sonar's range at 100 Hz, the fake autopilot on
its pty, the errors versus truth at 10 Hz — runs in one thread of its own on the same clock.
The IMU samples (truth and error models, ≈ 0.2 ms each in Python) are computed before the run,
as a function of the sample index, since the world is open loop.

The bridge runs on its own event loop in the calling thread and reads each sample on the DIO1
edge, exactly as ``mavnav run`` reads the chip. Measured for the load tests and benchmarks: the
loop latency (from the oldest pending edge's stamp to the callback that reads it, µs, as the
Navigator measures it on a real chip), the bridge thread's CPU time, and the errors versus truth.
"""

from __future__ import annotations

import sys
import threading
from array import array

from mavnav.bridge.loop import EventLoop, RealWaiter
from mavnav.bridge.rt_priority import set_normal_priority, set_rt_priority
from mavnav.bridge.runner import Navigator
from mavnav.config import Config
from mavnav.drivers.clock import MonotonicClock, thread_cpu_ns, thread_cpu_us
from mavnav.sitl.devices.timer_line import TimerLineRequest
from mavnav.sitl.runner import ErrorLog, SimulatedVehicle, SitlOptions, sample_errors

START_DELAY_NS = 20_000_000     # the chip's first sample, after the threads are up
# The world's thread shares the GIL with the bridge (on a vehicle the bridge is alone in its
# process): a thread that wants the GIL waits up to the switch interval (5 ms by default, four IMU
# periods) for the holder to let go. During a run the interval is 0.25 ms, then restored.
SWITCH_INTERVAL_S = 0.00025


class RealtimeSitl(SimulatedVehicle):
    """The same parts as :class:`mavnav.sitl.runner.SitlRun`, on real time: a free-running IMU,
    the rest of the world in one thread, the bridge in the calling thread."""

    def __init__(self, config: Config, options: SitlOptions, out=print) -> None:
        super().__init__(config, options, MonotonicClock(), data_ready=TimerLineRequest())
        c = config
        self.world_loop = EventLoop(self.clock, RealWaiter(self.clock))
        self._imu_period_ns = round(self.world.imu.sample_period_us * 1000)
        self.world.imu.load_samples(self._precompute_imu(self.duration_s + 1.0))
        self.errors = ErrorLog()
        self.loop = EventLoop(self.clock, RealWaiter(self.clock))
        self.navigator = Navigator(self.bridge, self.loop, self.imu, self.gps, self.sonar, c.imu.sample_rate_hz,
                                   c.mavlink.status_rate_hz, 1.0 if options.status else 0.0, out)
        self.latency_us = self.navigator.latency_log = array("q")   # oldest pending edge → its callback
        self.bridge_cpu_us = 0
        self.wall_us = 0
        self.rt_refused = ""          # why --rt-priority could not be set ("" if it was, or was not asked)

    def _precompute_imu(self, seconds: float) -> list:
        """(gyro, accel, mag, pressure) of every IMU sample of the run, by index, computed before it
        (the fake encodes them into register images when it starts running free)."""
        n = int(seconds * 1e9 / self._imu_period_ns) + 1
        out = []
        for k in range(n):
            truth = self.trajectory.state(k * self._imu_period_ns / 1e9)
            gyro, accel, mag, pressure = self.world.imu_model.sample(truth)
            out.append((tuple(map(float, gyro)), tuple(map(float, accel)), tuple(map(float, mag)), float(pressure)))
        return out

    def _start_world(self, start_us: int) -> None:
        w = self.world_loop
        w.every(1e6 / self.world.gps_model.errors.rate_hz, self.world.update_gps, start_us, priority=1)
        w.every(10_000, self.world.update_sonar, start_us, priority=1)
        if self.autopilot is not None:
            w.every(5_000, self.autopilot.pump, start_us, priority=4)
        w.every(100_000, lambda: sample_errors(self.bridge.ekf, self.world, self.errors), start_us, priority=8)

    def _run_world(self, until_us: int) -> None:
        """The world's thread. With ``rt_priority`` it runs one below the bridge, still above every
        normal process: it shares the GIL with the bridge, and a holder preempted by another
        process would keep the bridge waiting for a whole time slice (priority inversion)."""
        if self.options.rt_priority:
            set_rt_priority(max(1, self.options.rt_priority - 1))
        self.world_loop.run(until_us=until_us)

    def run(self) -> dict[str, tuple[float, float]]:
        start_ns = self.clock.now_ns() + START_DELAY_NS
        self.world.restart_time(start_ns // 1000)          # scenario time 0: the chip's first sample
        self.world.imu.run_free(start_ns, self.clock.now_ns)
        self.world.imu.count_cpu(thread_cpu_ns)             # the fake chip's frames: not the bridge's cost
        self._start_world(start_ns // 1000)
        start = self.clock.now_us()
        end = start_ns // 1000 + round(self.duration_s * 1e6)
        world = threading.Thread(target=self._run_world, args=(end + 50_000,), name="sitl-world", daemon=True)
        switch = sys.getswitchinterval()
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        world.start()
        self.rt_refused = set_rt_priority(self.options.rt_priority)
        cpu0 = thread_cpu_us()
        try:
            self.loop.run(until_us=end)
        finally:
            self.bridge_cpu_us = thread_cpu_us() - cpu0
            self.wall_us = self.clock.now_us() - start
            if self.options.rt_priority:
                set_normal_priority()
            sys.setswitchinterval(switch)
            # a sample is lost once the next one overwrote it: judge the last ones two periods back
            self.world.imu.catch_up(self.clock.now_ns() - 2 * self._imu_period_ns)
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
            f"{bridge_cpu_pct(sim):.1f} % of one core (the fake SPI chip's "
            f"{100 * fake.cpu_ns / 1000 / max(1, sim.wall_us):.1f} % taken out)")


def bridge_cpu_pct(sim: RealtimeSitl) -> float:
    """The bridge thread's CPU share of one core, the fake SPI chip's frames (run in it) taken out."""
    return 100.0 * (sim.bridge_cpu_us - sim.world.imu.cpu_ns / 1000) / max(1, sim.wall_us)
