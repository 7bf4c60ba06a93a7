"""The bridge: sensors in, estimator, MAVLink out and in. Synchronous and clock-injected, so the
real-time runner, the SITL and the tests all drive the same object.

Inputs: :meth:`Bridge.on_imu`, :meth:`on_gps`, :meth:`on_range` (driver samples),
:meth:`on_link_data` (bytes from a link) and :meth:`tick` (timers). Outputs are written to the
links as they become due: ODOMETRY and ATTITUDE_QUATERNION right after the IMU sample that
makes them due (lowest latency), DISTANCE_SENSOR per sonar reading, HEARTBEAT at 1 Hz,
PARAM_VALUE paced, STATUSTEXT rate limited (2/s, repeats within 5 s dropped).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink2

from mavnav.bridge import messages
from mavnav.bridge.codec import Codec
from mavnav.bridge.health import Health
from mavnav.bridge.param_protocol import ParamServer
from mavnav.drivers.clock import Clock
from mavnav.drivers.samples import GpsFix, ImuSample, RangeSample
from mavnav.estimator.params import ParamError, ParamSpec, get_value, param_schema
from mavnav.pipeline import Pipeline

STATUSTEXT_PERIOD_US = 500_000
STATUSTEXT_REPEAT_US = 5_000_000
HEARTBEAT_PERIOD_US = 1_000_000


@dataclass(frozen=True)
class BridgeOptions:
    system_id: int = 1
    component_id: int = 191
    frame_id: int = mavlink2.MAV_FRAME_LOCAL_FRD
    estimator_type: int = mavlink2.MAV_ESTIMATOR_TYPE_VIO
    odometry_rate_hz: float = 30.0
    attitude_rate_hz: float = 50.0
    forward: bool = True
    sonar_min_m: float = 0.20
    sonar_max_m: float = 7.65
    raw_imu_rate_hz: float = 0.0
    raw_gps: bool = False


def output_specs(options: BridgeOptions) -> list[ParamSpec]:
    """The bridge's own live parameters (appended after the estimator's in index order)."""
    return [
        ParamSpec("NAV_ODOM_HZ", "odometry_rate_hz", None, "Hz", options.odometry_rate_hz, 1.0, 50.0,
                  "ODOMETRY rate (ArduPilot drops it above 50 Hz)"),
        ParamSpec("NAV_ATT_HZ", "attitude_rate_hz", None, "Hz", options.attitude_rate_hz, 0.0, 100.0,
                  "ATTITUDE_QUATERNION rate, 0 off"),
    ]


@dataclass
class BridgeStats:
    messages_in: int = 0
    bad_frames: int = 0
    forwarded: int = 0
    sent: dict = field(default_factory=dict)


class Bridge:
    def __init__(self, pipeline: Pipeline, codec: Codec, clock: Clock, options: BridgeOptions,
                 links: list, persist=None) -> None:
        self.pipeline = pipeline
        self.ekf = pipeline.ekf
        pipeline.on_status = self.on_fusion
        self.codec = codec
        self.clock = clock
        self.options = options
        self.links = list(links)
        self.stats = BridgeStats()
        self.health = Health(self.notify)
        self.rates = {"odometry_rate_hz": options.odometry_rate_hz, "attitude_rate_hz": options.attitude_rate_hz}
        self._statustext: deque[tuple[int, str]] = deque(maxlen=16)
        self._recent_text: dict[str, int] = {}
        self._next = {"odometry": 0, "attitude": 0, "heartbeat": 0, "statustext": 0, "raw_imu": 0}
        self._gated: dict[str, bool] = {}
        self._bridge_specs = output_specs(options)
        self.params = ParamServer(options.system_id, options.component_id, list(param_schema()) + self._bridge_specs,
                                  self.param_value, self.apply_params, persist or (lambda values: None), self.notify)
        self.sinks: list = []          # callables(bytes) that see every frame we send (recorder)
        self.recorders: list = []      # objects with imu(sample) / gps(fix) / range(sample), fed raw samples

    # -- parameters --------------------------------------------------------------------------------
    def param_value(self, name: str) -> float:
        for spec in self._bridge_specs:
            if spec.name == name:
                return self.rates[spec.field]
        return get_value(self.ekf.params, next(s for s in param_schema() if s.name == name))

    def apply_params(self, changes: dict[str, float]) -> None:
        """Validate everything first, then swap: all of ``changes`` or none."""
        bridge = {s.name: s for s in self._bridge_specs}
        ekf_changes = {k: v for k, v in changes.items() if k not in bridge}
        new_rates = dict(self.rates)
        for name, value in changes.items():
            if name in bridge:
                spec = bridge[name]
                if not spec.min <= value <= spec.max:
                    raise ParamError(f"{name}={value:g} outside [{spec.min:g},{spec.max:g}] {spec.unit}")
                new_rates[spec.field] = float(value)
        if ekf_changes:
            self.ekf.set_params(ekf_changes)     # raises before anything changed
        self.rates = new_rates

    # -- sensors ------------------------------------------------------------------------------------
    def on_imu(self, sample: ImuSample) -> None:
        for recorder in self.recorders:
            recorder.imu(sample)
        self.health.seen("imu", sample.t_us)
        started = self.ekf.initialized
        self.pipeline.on_imu(sample)
        now = sample.t_us
        if not started and self.ekf.initialized:
            self._announce_start()
        if self.options.raw_imu_rate_hz > 0 and self._due("raw_imu", now, self.options.raw_imu_rate_hz):
            self.send(messages.highres_imu(sample))
        if not self.ekf.initialized:
            return
        if self._due("odometry", now, self.rates["odometry_rate_hz"]):
            self.send(messages.odometry(self.ekf, now, self.options.frame_id, self.options.estimator_type,
                                        self.health.quality(self.ekf)))
        if self.rates["attitude_rate_hz"] > 0 and self._due("attitude", now, self.rates["attitude_rate_hz"]):
            self.send(messages.attitude_quaternion(self.ekf, now // 1000))

    def _announce_start(self) -> None:
        """The filter started: say where, and record the declination used (replay reads it back)."""
        origin = self.pipeline.origin
        decl = self.pipeline.options.declination_rad
        self.send(mavlink2.MAVLink_named_value_float_message(self.ekf_time_ms(), b"MAG_DECL", decl))
        self.notify(mavlink2.MAV_SEVERITY_INFO, f"EKF started {origin.lat_deg:.5f} {origin.lon_deg:.5f} "
                                                f"decl {math.degrees(decl):.1f}")

    def ekf_time_ms(self) -> int:
        last = self.pipeline.last_imu
        return last.t_us // 1000 if last is not None else 0

    def on_gps(self, fix: GpsFix) -> None:
        for recorder in self.recorders:
            recorder.gps(fix)
        self.health.seen("gps", fix.rx_t_us)
        self.pipeline.on_gps(fix)
        if self.options.raw_gps:
            self.send(messages.gps_raw_int(fix))

    def on_fusion(self, status) -> None:
        """Announce when a sensor starts or stops being refused by the innovation gate."""
        gated = status.reason == "gate"
        if gated != self._gated.get(status.sensor, False):
            self._gated[status.sensor] = gated
            if gated:
                # no numbers in the text: a flapping sensor is then announced once per 5 s
                self.notify(mavlink2.MAV_SEVERITY_WARNING, f"EKF: {status.sensor} rejected by gate")
            else:
                self.notify(mavlink2.MAV_SEVERITY_INFO, f"EKF: {status.sensor} accepted again")

    def on_range(self, sample: RangeSample) -> None:
        for recorder in self.recorders:
            recorder.range(sample)
        if sample.valid:
            self.health.seen("sonar", sample.t_us)
        usable = self.pipeline.on_range(sample)      # False for no echo (the ceiling) and a stuck sonar
        while self.pipeline.events:
            severity, text = self.pipeline.events.popleft()
            self.notify(mavlink2.MAV_SEVERITY_WARNING if severity == "warning" else mavlink2.MAV_SEVERITY_INFO, text)
        o = self.options
        self.send(messages.distance_sensor(sample.t_us // 1000, sample.range_m, usable, o.sonar_min_m,
                                           o.sonar_max_m, self.ekf.params.sonar_sigma_m))

    def _due(self, name: str, now_us: int, rate_hz: float) -> bool:
        if now_us < self._next[name]:
            return False
        period = round(1e6 / rate_hz)
        # keep the phase, but never burst to catch up after a stall
        self._next[name] = max(self._next[name] + period, now_us + period // 2) if self._next[name] else now_us + period
        return True

    # -- MAVLink in ---------------------------------------------------------------------------------
    def on_link_data(self, link, data: bytes) -> None:
        now = self.clock.now_us()
        for msg in self.codec.decode(link.name, data):
            kind = msg.get_type()
            if kind == "BAD_DATA":
                self.stats.bad_frames += 1
                continue
            self.stats.messages_in += 1
            if msg.get_srcSystem() == self.options.system_id and msg.get_srcComponent() == self.options.component_id:
                continue                    # our own frame echoed back
            if self.options.forward and not self._only_for_us(msg):
                raw = bytes(msg.get_msgbuf())
                for other in self.links:
                    if other is not link:
                        other.write(raw, now)
                        self.stats.forwarded += 1
            for reply in self._handle(msg, now):
                self.send(reply, [link])

    def _only_for_us(self, msg) -> bool:
        target_system = getattr(msg, "target_system", None)
        target_component = getattr(msg, "target_component", None)
        return target_system == self.options.system_id and target_component == self.options.component_id

    def _handle(self, msg, now_us: int) -> list:
        kind = msg.get_type()
        if kind == "TIMESYNC" and msg.tc1 == 0:
            return [messages.timesync_reply(now_us * 1000, msg.ts1)]
        if kind.startswith("PARAM_"):
            return self.params.handle(msg, now_us)
        return []

    # -- timers -------------------------------------------------------------------------------------
    def tick(self) -> None:
        now = self.clock.now_us()
        self.health.update(now, self.ekf)
        if now >= self._next["heartbeat"]:
            self._next["heartbeat"] = now + HEARTBEAT_PERIOD_US
            self.send(messages.heartbeat(self.health.system_status(self.ekf)))
        for msg in self.params.due(now):
            self.send(msg)
        if self._statustext and now >= self._next["statustext"]:
            self._next["statustext"] = now + STATUSTEXT_PERIOD_US
            severity, text = self._statustext.popleft()
            self.send(messages.statustext(severity, text))

    def notify(self, severity: int, text: str) -> None:
        """Queue a STATUSTEXT (the same text again within 5 s is dropped)."""
        now = self.clock.now_us()
        last = self._recent_text.get(text)
        if last is not None and now - last < STATUSTEXT_REPEAT_US:
            return
        self._recent_text[text] = now
        self._statustext.append((severity, text))

    # -- MAVLink out --------------------------------------------------------------------------------
    def send(self, msg, links: list | None = None) -> None:
        data = self.codec.encode(msg)
        now = self.clock.now_us()
        for link in self.links if links is None else links:
            link.write(data, now)
        kind = msg.get_type()
        self.stats.sent[kind] = self.stats.sent.get(kind, 0) + 1
        for sink in self.sinks:
            sink(data)
