"""Samples → estimator calls: alignment, origin, unit conversions and sensor policy.

Policy (the thesis's, extended for model ``bias``):

- Start-up: average the IMU at rest for ``align_s`` (roll/pitch from the accelerometer, yaw from
  the magnetometer), wait for the first good GPS fix (or use the configured origin), then start
  the filter. The NED origin is the fix's latitude/longitude, at ground level: its height minus
  the sonar range when the sonar is valid, so that the start sits at ``p_d = −range`` (the
  thesis's rest test: 0.70 m above the floor is ``p_d = −0.70``). The barometer's reference
  pressure is the mean pressure during alignment.
- Each IMU sample predicts; then whatever arrived since the last sample is fused in the
  thesis's priority order: GPS (position, then RMC velocity for model ``bias``), sonar, then
  magnetometer (at ``mag_rate_hz``), then barometer (model ``bias``, at ``baro_rate_hz``, only
  while the sonar has had no valid reading for 0.5 s: above its range).
- Invalid sonar samples and GPS fixes without a fix never reach the filter, nor does a sonar
  reading farther than 0.5 m from both of the two before it (a spike; a real step is fused from
  its second reading on).
- GPS latency: with ``gps_delay_compensation`` (model ``bias``) each fix is fused against the
  filter's state at its valid time (mavnav/state_history.py); otherwise it is fused as it arrives
  (the thesis's choice). The history restarts whenever the filter resets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mavnav.drivers.samples import GpsFix, ImuSample, RangeSample
from mavnav.estimator.alignment import align
from mavnav.estimator.ekf import Ekf, InitialSigmas
from mavnav.estimator.geodesy import GeoOrigin, geodetic_to_ned
from mavnav.estimator.measurements.baro_height import height_above_reference
from mavnav.estimator.measurements.gps_velocity import velocity_from_rmc
from mavnav.estimator.status import FusionStatus
from mavnav.state_history import StateHistory

SONAR_FRESH_US = 500_000
SONAR_SPIKE_M = 0.5          # a reading farther than this from both of the two before it is a spike


@dataclass
class PipelineOptions:
    align_s: float = 1.0
    declination_rad: float = 0.0
    mag_rate_hz: float = 10.0
    baro_rate_hz: float = 10.0
    use_gps_velocity: bool = True
    use_baro: bool = True
    origin: GeoOrigin | None = None
    imu_period_s: float = 1.0 / 819.2
    declination_fn: object = None   # (lat_deg, lon_deg, alt_m) -> rad, e.g. the WMM at the first fix
    gps_delay_compensation: bool = False   # fuse fixes against the state at their valid time
    gps_history_s: float = 1.0             # how far back that state is kept (≥ the GPS latency)


@dataclass
class PipelineStats:
    imu: int = 0
    gps: int = 0
    sonar_valid: int = 0
    sonar_invalid: int = 0
    predict_rejected: int = 0
    imu_gaps: int = 0
    timing_anomalies: int = 0
    rejected_inputs: int = 0
    sonar_spikes: int = 0
    statuses: dict = field(default_factory=dict)   # sensor → last FusionStatus


class Pipeline:
    """Owns the estimator's inputs; every fusion's status goes to :attr:`on_status` too."""

    def __init__(self, ekf: Ekf, options: PipelineOptions, on_status=None) -> None:
        self.ekf = ekf
        self.options = options
        self.on_status = on_status
        self.origin: GeoOrigin | None = options.origin
        self.stats = PipelineStats()
        self._align: list[ImuSample] = []
        self._align_ranges: list[RangeSample] = []
        self._recent_ranges: list[float] = []
        self._last_imu: ImuSample | None = None
        self._gps: list[GpsFix] = []
        self._sonar: list[RangeSample] = []
        self._last_valid_range_us: int | None = None
        self._next_mag_us = 0
        self._next_baro_us = 0
        self._ref_pressure_pa: float | None = None
        self._start_height_m = 0.0
        self._history = StateHistory(round(options.gps_history_s * 1e6))
        self._resets_seen = 0

    @property
    def initialized(self) -> bool:
        return self.ekf.initialized

    @property
    def last_imu(self) -> ImuSample | None:
        return self._last_imu

    # -- inputs ----------------------------------------------------------------------------------
    def on_gps(self, fix: GpsFix) -> None:
        self.stats.gps += 1
        if not math.isfinite(fix.lat_deg + fix.lon_deg + fix.alt_msl_m + fix.geoid_sep_m):
            self.stats.rejected_inputs += 1      # a broken fix must not become the origin
            return
        self._gps.append(fix)

    def on_range(self, sample: RangeSample) -> None:
        if sample.valid and math.isfinite(sample.range_m):
            self.stats.sonar_valid += 1
            recent, self._recent_ranges = self._recent_ranges, [*self._recent_ranges[-1:], sample.range_m]
            if not any(abs(sample.range_m - r) <= SONAR_SPIKE_M for r in recent):
                # the MB1242's "large noise spikes" (thesis ch. 5.1): not fused until a second
                # reading agrees (a real step, e.g. flying over a table, passes one sample later)
                self.stats.sonar_spikes += 1
                return
            if not self.ekf.initialized:
                self._align_ranges.append(sample)
                del self._align_ranges[:-64]
            # arrival on the IMU timeline (a replayed DISTANCE_SENSOR only keeps ms)
            self._last_valid_range_us = self._last_imu.t_us if self._last_imu is not None else sample.t_us
            self._sonar.append(sample)
        else:
            self.stats.sonar_invalid += 1

    def on_imu(self, sample: ImuSample) -> None:
        self.stats.imu += 1
        previous, self._last_imu = self._last_imu, sample
        if not self.ekf.initialized:
            self._try_start(sample)
            return
        period = self.options.imu_period_s
        dt = (sample.t_us - previous.t_us) / 1e6 if previous is not None else period
        if dt > self.ekf.options.max_dt_s:
            self.stats.imu_gaps += 1
            dt = self.ekf.options.max_dt_s
        elif dt < 0.2 * period:
            # a stamp that jittered back or bunched up (Linux is not real time): integrate the
            # nominal period rather than a negative or tiny one, and count it
            self.stats.timing_anomalies += 1
            dt = period
        if not self.ekf.predict(sample.gyro_rad_s, sample.accel_m_s2, dt, sample.t_us).ok:
            self.stats.predict_rejected += 1
        if not self.options.gps_delay_compensation:
            self._fuse_pending(sample)
            return
        ekf = self.ekf
        if ekf.reset_counter != self._resets_seen:   # a reset jumped the state: the past no longer matches
            self._resets_seen = ekf.reset_counter
            self._history.clear()
        x_predicted = ekf.x
        predicted = x_predicted[0:6].tolist()
        self._history.after_predict(sample.t_us, predicted)
        self._fuse_pending(sample)
        if ekf.x is not x_predicted:                  # something was fused (every update makes a new x)
            self._history.after_fusion(predicted, ekf.x[0:6].tolist())

    # -- start-up --------------------------------------------------------------------------------
    def _try_start(self, sample: ImuSample) -> None:
        if not math.isfinite(sum(sample.gyro_rad_s) + sum(sample.accel_m_s2) + sum(sample.mag_gauss)
                             + sample.pressure_pa):
            self.stats.rejected_inputs += 1      # NaN/inf must not enter the alignment average
            return
        self._align.append(sample)
        need = max(1, round(self.options.align_s / self.options.imu_period_s))
        if len(self._align) > 4 * need:
            del self._align[:-need]
        if len(self._align) < need or (self.origin is None and not self._gps):
            self._sonar.clear()
            return
        recent_start_us = self._align[-need].t_us
        recent = self._align[-need:]
        accel = np.mean([s.accel_m_s2 for s in recent], axis=0)
        mag = np.mean([s.mag_gauss for s in recent], axis=0)
        pressure = float(np.mean([s.pressure_pa for s in recent]))
        # the median of the sonar readings during alignment: one spike must not set the ground
        recent = [r.range_m for r in self._align_ranges if r.t_us >= recent_start_us]
        height = float(np.median(recent)) if recent else 0.0
        pos = np.array([0.0, 0.0, -height])
        if self._gps:
            # the median of the fixes during alignment: one outlier must not set the origin
            window = [f for f in self._gps if f.rx_t_us >= recent_start_us] or self._gps[-1:]
            lat, lon, h = (float(np.median([getattr(f, key) for f in window]))
                           for key in ("lat_deg", "lon_deg", "height_m"))
            if self.origin is None:
                self.origin = GeoOrigin(lat, lon, h - height)
            pos = geodetic_to_ned(self.origin, lat, lon, h)
        if height > 0:
            pos[2] = -height
        if self.options.declination_fn is not None:
            self.options.declination_rad = self.options.declination_fn(self.origin.lat_deg, self.origin.lon_deg,
                                                                       self.origin.alt_m)
        # float32 precision (1e-7 rad): the value a record's NAMED_VALUE_FLOAT MAG_DECL carries exactly
        self.options.declination_rad = float(np.float32(self.options.declination_rad))
        has_mag = math.isfinite(float(np.sum(mag))) and np.hypot(mag[0], mag[1]) > 1e-6
        q = align(accel, mag if has_mag else None, self.options.declination_rad)
        p = self.ekf.params
        # static alignment: the vehicle is at rest (0.1 m/s), and the sonar, when it gave the
        # height, knows it to a few cm — a large initial σ there lets the first readings pull hard
        sigmas = InitialSigmas(pos_m=p.gps_xy_sigma_m, pos_down_m=0.05 if height > 0 else None, vel_m_s=0.1)
        self.ekf.initialize(pos, [0.0, 0.0, 0.0], q, sigmas)
        self._ref_pressure_pa = pressure if pressure > 0 else None
        self._start_height_m = -float(pos[2])
        self._gps.clear()
        self._sonar.clear()
        self._align.clear()
        self._align_ranges.clear()

    # -- fusion in priority order ----------------------------------------------------------------
    def _fuse_pending(self, sample: ImuSample) -> None:
        ekf = self.ekf
        for fix in self._gps:
            pos = geodetic_to_ned(self.origin, fix.lat_deg, fix.lon_deg, fix.height_m)
            shift = self._history.shift_since(fix.t_us) if self.options.gps_delay_compensation else None
            if shift:
                pos = pos + shift[0:3]
            self._report(ekf.fuse_gps_position(pos, fix.t_us))
            if self.options.use_gps_velocity and ekf.layout.has_bias and fix.speed_m_s is not None:
                vel = velocity_from_rmc(fix.speed_m_s, math.radians(fix.course_deg or 0.0))
                if shift:
                    vel = vel + shift[3:5]
                self._report(ekf.fuse_gps_velocity(vel, fix.t_us))
        self._gps.clear()
        for r in self._sonar:
            self._report(ekf.fuse_sonar(r.range_m, r.t_us))
        self._sonar.clear()
        t = sample.t_us
        if t >= self._next_mag_us:
            self._next_mag_us = t + round(1e6 / self.options.mag_rate_hz)
            self._report(ekf.fuse_mag(np.array(sample.mag_gauss), self.options.declination_rad, t))
        if self.options.use_baro and ekf.layout.has_bias and t >= self._next_baro_us and self._ref_pressure_pa:
            self._next_baro_us = t + round(1e6 / self.options.baro_rate_hz)
            if self._last_valid_range_us is None or t - self._last_valid_range_us > SONAR_FRESH_US:
                h = height_above_reference(sample.pressure_pa, self._ref_pressure_pa) + self._start_height_m
                self._report(ekf.fuse_baro(h, t))

    def _report(self, status: FusionStatus) -> None:
        self.stats.statuses[status.sensor] = status
        if self.on_status is not None:
            self.on_status(status)
