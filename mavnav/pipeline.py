"""Samples → estimator calls: alignment, origin, unit conversions and sensor policy.

Policy (the thesis's, extended for model ``bias``):

- Start-up (a log that starts mid-flight, GPS speed above 1 m/s: model ``bias`` starts from the
  fix's velocity with a wider attitude σ instead of from rest): average the IMU at rest for
  ``align_s`` (roll/pitch from the accelerometer, yaw from the magnetometer), wait for the first
  good GPS fix (or use the configured origin), then start the filter. The NED origin is the fix's
  latitude/longitude, at ground level: its height minus the sonar range when the sonar is valid,
  so that the start sits at ``p_d = −range`` (the thesis's rest test: 0.70 m above the floor is
  ``p_d = −0.70``). The barometer's reference
  pressure is the mean pressure during alignment.
- Each IMU sample predicts (model ``thesis``), or goes through the IMU front end
  (estimator/imu_frontend.py: delta angle/velocity with coning and sculling, one predict per
  ``filter_rate_hz`` interval, low-rate logs one per sample; model ``bias``); after each predict
  whatever arrived since the last one is fused in the thesis's priority order: GPS (position,
  then RMC velocity for model ``bias``), sonar, then magnetometer (at ``mag_rate_hz``), then
  barometer (model ``bias``, at ``baro_rate_hz``, only while the sonar has had no valid reading
  for 0.5 s: above its range).
- Invalid sonar samples and GPS fixes without a fix never reach the filter, nor does a sonar
  reading farther than 0.5 m from both of the two before it (a spike; a real step is fused from
  its second reading on; after a gap of 0.5 s the first reading always waits for a second).
- Sonar range limits: a reading at or above ``sonar_max_m`` is "no echo" (the MB1242 reports its
  765 cm ceiling when it hears nothing), never a height, whatever the sample says (a replayed
  record may predate that rule). :meth:`Pipeline.on_range` returns whether the reading is usable,
  and the bridge marks DISTANCE_SENSOR invalid when it is not, so the autopilot does not fuse it
  either.
- Above the sonar's range the barometer holds the height. Its offset to the estimate is tracked
  while the sonar is fused (``BARO_OFFSET_GAIN`` per reading, ≈ 2 s), so the handover is
  continuous, as ArduPilot does when it changes height source.
- Back in range the sonar wins: the ground is where the sonar says it is, not where a drifted
  estimate thinks. If its reading fails the innovation gate just after a gap (> 0.5 s without a
  usable reading: out of range, or stuck), or keeps failing it for ``SONAR_GATE_TIMEOUT_US`` while
  it moves, the
  down position is reset to the sonar's height (``Ekf.reset_down``; ``reset_counter`` increments,
  as PX4's ekf2 resets to the range finder when it starts using it) instead of refusing it forever.
- Stuck sonar: the same reading (within 1 cm) while the barometer says the vehicle climbed or
  descended by more than k·σ within ``STUCK_WINDOW_US`` — k = ``STUCK_SIGMAS``, σ = √(σ_sonar² +
  σ_smooth²), σ_smooth the baro σ after its low-pass (``BARO_SMOOTH_GAIN``): ≈ 0.7 m with the
  defaults — is reported once (:attr:`Pipeline.events` → STATUSTEXT), marked invalid in
  DISTANCE_SENSOR and excluded until the reading moves. The barometer is the witness because
  the estimate itself is held by the stuck sonar while it is fused; for the same reason neither
  the baro offset nor the gate-timeout reset trusts a reading that has stopped moving.
- IMU saturation (a sample with an axis at full scale: the true value is unknown, larger): the
  filter coasts through the episode, holding attitude and velocity (a clipped reading is wrong by
  an unknown amount; a shake beyond the range averages out, its clipped readings do not; the
  episode lasts until ``SAT_HOLD_US`` without a saturated sample), and is made at least as
  uncertain as the episode could have made it — attitude σ growing at ``SAT_ATT_RATE_RAD_S`` and
  velocity σ at ``SAT_VEL_RATE_M_S2`` per second of it (position σ as its integral), up to caps —
  so that the GPS and magnetometer updates after it pull the state back within seconds instead
  of being refused by the gate while the estimate diverges.
- GPS latency: with ``gps_delay_compensation`` (model ``bias``) each fix is fused against the
  filter's state at its valid time (mavnav/state_history.py); otherwise it is fused as it arrives
  (the thesis's choice). The history restarts whenever the filter resets. A sonar reading
  (stamped when its ranging started, fused one cycle later) is moved to now the same way.
"""

from __future__ import annotations

import math
import statistics
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from mavnav import sample_checks
from mavnav.drivers.samples import GpsFix, ImuSample, RangeSample
from mavnav.estimator.alignment import align
from mavnav.estimator.conventions import STANDARD_GRAVITY_M_S2
from mavnav.estimator.ekf import Ekf, InitialSigmas
from mavnav.estimator.geodesy import GeoOrigin, geodetic_to_ned, ned_to_geodetic
from mavnav.estimator.imu_frontend import DEFAULT_FILTER_RATE_HZ, ImuFrontEnd
from mavnav.estimator.measurements import gps_position, gps_velocity, mag_yaw
from mavnav.estimator.measurements.baro_height import height_above_reference
from mavnav.estimator.measurements.gps_velocity import velocity_from_rmc
from mavnav.estimator.quaternion import quat_to_dcm
from mavnav.estimator.state import ACCEL_BIAS, GYRO_BIAS, QUAT
from mavnav.estimator.status import FusionStatus
from mavnav.state_history import StateHistory

SONAR_FRESH_US = 500_000
MOVING_START_M_S = 1.0       # model bias: a start faster than this takes its velocity from the GPS
PENDING_LIMIT = 64           # fixes / ranges kept for the next IMU sample or the alignment
SONAR_SPIKE_M = 0.5          # a reading farther than this from both of the two before it is a spike
SONAR_GATE_TIMEOUT_US = 1_000_000   # refused this long in a row: the height is reset to the sonar
BARO_OFFSET_GAIN = 0.05      # per baro reading at 10 Hz: the offset follows the estimate in ≈ 2 s
BARO_SMOOTH_GAIN = 0.2       # the stuck-sonar witness: baro height low-passed over ≈ 0.5 s
STUCK_SIGMAS = 4.0
BARO_OFFSET_MOVING_US = 2_000_000   # the baro offset learns only from a sonar whose reading moves
STUCK_WINDOW_US = 10_000_000
STUCK_SAME_CM = 1            # the MB1242's resolution
# How uncertain a saturation episode makes the filter, per second of it, and where that stops.
# Modest on purpose: the filter coasts through the episode, so what it may miss is the motion the
# clipping hid; wide attitude/velocity/position variances let GPS altitude noise and mag noise
# through during the coast, and in hover the tilt error then hides in the accelerometer bias.
SAT_ATT_RATE_RAD_S = 0.5
SAT_VEL_RATE_M_S2 = 2.0
SAT_ATT_CAP_RAD = 0.1
SAT_VEL_CAP_M_S = 10.0
SAT_POS_CAP_M = 100.0
# The samples between clipped ones in a shake are no better (only their peaks stayed in range):
# the whole episode is coasted, and it ends after this long without a saturated sample.
SAT_HOLD_US = 100_000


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
    filter_rate_hz: float = DEFAULT_FILTER_RATE_HZ   # model bias: EKF predict rate (IMU front end)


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
    sonar_stuck: int = 0
    sonar_resets: int = 0
    imu_saturated: int = 0
    statuses: dict = field(default_factory=dict)   # sensor → last FusionStatus
    warnings: list = field(default_factory=list)   # once each, e.g. the IMU too slow for the motion


class StuckSonar:
    """Same reading while the barometer moves: see the module docstring."""

    def __init__(self) -> None:
        self.raw_cm: int | None = None
        self.run_start_us = 0          # when the reading last changed by more than 1 cm
        self.stuck = False
        self._heights: deque[tuple[int, float]] = deque()

    def constant_since(self, t_us: int) -> bool:
        """The reading has not moved since ``t_us``."""
        return self.raw_cm is not None and self.run_start_us <= t_us

    def update(self, raw_cm: int, t_us: int, baro_m: float | None, threshold_m: float) -> str | None:
        """Feed one valid reading; returns a message when the verdict changes."""
        if self.raw_cm is None or abs(raw_cm - self.raw_cm) > STUCK_SAME_CM:
            was_stuck = self.stuck
            self.raw_cm, self.stuck, self.run_start_us = raw_cm, False, t_us
            self._heights.clear()
            return "SONAR moving again: re-admitted" if was_stuck else None
        if baro_m is None or self.stuck:
            return None
        self._heights.append((t_us, baro_m))
        while self._heights[0][0] < t_us - STUCK_WINDOW_US:
            self._heights.popleft()
        if abs(baro_m - self._heights[0][1]) > threshold_m:
            self.stuck = True
            return f"SONAR stuck at {raw_cm / 100:.2f} m: excluded"
        return None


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
        self.events: deque[tuple[str, str]] = deque(maxlen=16)   # (severity "warning"/"info", text)
        self._stuck = StuckSonar()
        self._baro_offset_m = 0.0
        self._baro_smooth_m: float | None = None
        self._last_fused_sonar_us: int | None = None
        self._last_usable_range_us: int | None = None
        self._sonar_returned = True       # the latest usable reading came after a gap (or is the first)
        self._sonar_gated_since_us: int | None = None
        self._mag_ref: tuple[float, float] | None = None
        self._frontend = ImuFrontEnd(options.filter_rate_hz) if ekf.layout.has_bias else None
        self._start_height_from_sonar: float | None = None
        self._saturated_since_us: int | None = None     # start of the saturation episode, if in one
        self._last_saturated_us = 0

    @property
    def initialized(self) -> bool:
        return self.ekf.initialized

    @property
    def last_imu(self) -> ImuSample | None:
        return self._last_imu

    # -- inputs ----------------------------------------------------------------------------------
    def on_gps(self, fix: GpsFix) -> None:
        self.stats.gps += 1
        if sample_checks.gps_problem(fix):
            self.stats.rejected_inputs += 1      # a broken fix must not become the origin
            return
        self._gps.append(fix)
        del self._gps[:-PENDING_LIMIT]           # bounded while no IMU sample drains it (a dead IMU)

    def on_range(self, sample: RangeSample) -> bool:
        """Take a sonar reading; True if it is a usable distance (not no-echo, invalid or stuck)."""
        if not (sample.valid and math.isfinite(sample.range_m) and sample.range_m < self.ekf.options.sonar_max_m):
            self.stats.sonar_invalid += 1
            return False
        t_us = sample.t_us - sample.t_us % 1000    # the policy's clock: what a replayed record keeps (ms)
        p = self.ekf.params
        smooth_sigma_m = p.baro_sigma_m * math.sqrt(BARO_SMOOTH_GAIN / (2.0 - BARO_SMOOTH_GAIN))
        verdict = self._stuck.update(sample.raw_cm if sample.raw_cm >= 0 else round(sample.range_m * 100), t_us,
                                     self._baro_smooth_m, STUCK_SIGMAS * math.hypot(p.sonar_sigma_m, smooth_sigma_m))
        if verdict:
            self.events.append(("warning" if self._stuck.stuck else "info", verdict))
            if self._stuck.stuck and self.ekf.initialized:
                # the filter followed the stuck reading while it was fused: the baro is the witness
                self.ekf.reset_down(-(self._baro_smooth_m + self._baro_offset_m), 2 * smooth_sigma_m,
                                    "height reset to baro: sonar stuck")
        if self._stuck.stuck:
            self.stats.sonar_stuck += 1
            return False
        previous, self._last_usable_range_us = self._last_usable_range_us, t_us
        if previous is None or t_us - previous > SONAR_FRESH_US:
            # back after a gap: the readings from before say nothing about this one, and a spike
            # must not become the new height, so two fresh readings have to agree first
            self._sonar_returned, self._recent_ranges = True, []
        self.stats.sonar_valid += 1
        recent, self._recent_ranges = self._recent_ranges, [*self._recent_ranges[-1:], sample.range_m]
        if not any(abs(sample.range_m - r) <= SONAR_SPIKE_M for r in recent):
            # the MB1242's "large noise spikes" (thesis ch. 5.1): not fused until a second
            # reading agrees (a real step, e.g. flying over a table, passes one sample later);
            # the autopilot is told it is invalid too
            self.stats.sonar_spikes += 1
            return False
        if not self.ekf.initialized:
            self._align_ranges.append(sample)
            del self._align_ranges[:-64]
        # arrival on the IMU timeline (a replayed DISTANCE_SENSOR only keeps ms)
        self._last_valid_range_us = self._last_imu.t_us if self._last_imu is not None else sample.t_us
        self._sonar.append(sample)
        del self._sonar[:-PENDING_LIMIT]           # bounded while no IMU sample drains it (a dead IMU)
        return True

    def on_imu(self, sample: ImuSample) -> None:
        self.stats.imu += 1
        if not sample_checks.motion_ok(sample):
            self.stats.rejected_inputs += 1      # non-finite or impossible: never integrated
            return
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
        if sample.saturated:
            self._last_saturated_us = sample.t_us
            if self._saturated_since_us is None:
                self._saturated_since_us = sample.t_us
        elif self._saturated_since_us is not None and sample.t_us - self._last_saturated_us > SAT_HOLD_US:
            self._saturated_since_us = None
        coasting = self._saturated_since_us is not None
        gyro, accel = self._coast_inputs() if coasting else (sample.gyro_rad_s, sample.accel_m_s2)
        if self._frontend is None:           # model thesis: one predict per sample, as the thesis wrote it
            ok = self.ekf.predict(gyro, accel, dt, sample.t_us).ok
        else:                                # model bias: delta angle/velocity at the filter rate
            d = self._frontend.add(sample.t_us, gyro, accel, dt)
            if self._frontend.warning is not None and self._frontend.warning not in self.stats.warnings:
                self.stats.warnings.append(self._frontend.warning)
                self.events.append(("warning", self._frontend.warning))     # → STATUSTEXT, once
            if d is None:
                return                       # fusions wait for the end of the filter interval
            ok = self.ekf.predict(d.gyro_rad_s, d.accel_m_s2, d.dt_s, d.t_us, d.samples, d.extra_gyro_var,
                                  d.extra_accel_var).ok
        if not ok:
            self.stats.predict_rejected += 1
        if coasting:
            self._widen_for_saturation(sample.t_us, dt)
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

    def _coast_inputs(self) -> tuple[list[float], list[float]]:
        """The IMU reading of a vehicle holding its attitude and velocity, as the filter sees it
        (its biases included): what a clipped sample is replaced by."""
        ekf = self.ekf
        gyro_bias, accel_bias = (ekf.x[GYRO_BIAS], ekf.x[ACCEL_BIAS]) if ekf.layout.has_bias else ((0.0,) * 3,) * 2
        f_body = quat_to_dcm(ekf.x[QUAT]).T @ np.array([0.0, 0.0, -STANDARD_GRAVITY_M_S2])
        return [float(b) for b in gyro_bias], [float(f + b) for f, b in zip(f_body, accel_bias, strict=True)]

    def _widen_for_saturation(self, t_us: int, dt_s: float) -> None:
        self.stats.imu_saturated += 1
        tau = (t_us - self._saturated_since_us) / 1e6 + dt_s
        self.ekf.widen(min(SAT_ATT_CAP_RAD, SAT_ATT_RATE_RAD_S * tau), min(SAT_VEL_CAP_M_S, SAT_VEL_RATE_M_S2 * tau),
                       min(SAT_POS_CAP_M, 0.5 * SAT_VEL_RATE_M_S2 * tau * tau))

    # -- start-up --------------------------------------------------------------------------------
    def _try_start(self, sample: ImuSample) -> None:
        if not sample_checks.mag_ok(sample.mag_gauss):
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
        # an imported log carries 0 Pa until its first barometer reading: no pressure, not a reading
        pressures = [s.pressure_pa for s in recent if s.pressure_pa > 0]
        pressure = float(np.mean(pressures)) if pressures else 0.0
        # the median of the sonar readings during alignment: one spike must not set the ground
        recent = [r.range_m for r in self._align_ranges if r.t_us >= recent_start_us]
        height = float(statistics.median(recent)) if recent else 0.0
        pos = np.array([0.0, 0.0, -height])
        origin_from_fix = False
        if self._gps:
            # the median of the fixes during alignment: one outlier must not set the origin
            window = [f for f in self._gps if f.rx_t_us >= recent_start_us] or self._gps[-1:]
            lat, lon, h = (float(statistics.median([getattr(f, key) for f in window]))
                           for key in ("lat_deg", "lon_deg", "height_m"))
            origin_from_fix = self.origin is None
            if origin_from_fix:
                self.origin = GeoOrigin(lat, lon, h - height)
            pos = geodetic_to_ned(self.origin, lat, lon, h)
        self._start_height_from_sonar = height if height > 0 else None
        if height > 0:
            pos[2] = -height
        if self.options.declination_fn is not None:
            self.options.declination_rad = self.options.declination_fn(self.origin.lat_deg, self.origin.lon_deg,
                                                                       self.origin.alt_m)
        # float32 precision (1e-7 rad): the value a record's NAMED_VALUE_FLOAT MAG_DECL carries exactly
        self.options.declination_rad = float(np.float32(self.options.declination_rad))
        has_mag = math.isfinite(float(np.sum(mag))) and np.hypot(mag[0], mag[1]) > 1e-6
        q = align(accel, mag if has_mag else None, self.options.declination_rad)
        # the undisturbed field: its magnitude and dip at alignment (motors idle or off)
        self._mag_ref = mag_yaw.field_magnitude_and_inclination(mag, q) if has_mag else None
        pos = self._reference_point(pos, q, origin_from_fix)
        p = self.ekf.params
        # static alignment: the vehicle is at rest (0.1 m/s), and the sonar, when it gave the
        # height, knows it to a few cm — a large initial σ there lets the first readings pull hard
        sigmas = InitialSigmas(pos_m=p.gps_xy_sigma_m, pos_down_m=0.05 if height > 0 else None, vel_m_s=0.1)
        vel = [0.0, 0.0, 0.0]
        moving = self._gps[-1] if self._gps and self._gps[-1].speed_m_s is not None else None
        if moving is not None and moving.speed_m_s > MOVING_START_M_S and self.ekf.layout.has_bias:
            # a log that starts mid-flight: start from the GPS velocity, not from rest
            vel = [*velocity_from_rmc(moving.speed_m_s, math.radians(moving.course_deg or 0.0)), 0.0]
            sigmas = InitialSigmas(pos_m=p.gps_xy_sigma_m, vel_m_s=max(0.5, p.gps_vel_sigma_m_s),
                                   roll_pitch_rad=0.1)
        self.ekf.initialize(pos, vel, q, sigmas)
        self._ref_pressure_pa = pressure if sample_checks.pressure_ok(pressure) else None   # else: no baro
        self._start_height_m = -float(pos[2])
        self._gps.clear()
        self._sonar.clear()
        self._align.clear()
        self._align_ranges.clear()

    def _reference_point(self, pos: np.ndarray, q: np.ndarray, derived_origin: bool) -> np.ndarray:
        """The start position of the IMU (the filter's reference point) from where the antenna and
        the sonar found theirs: minus the lever arms turned by the aligned attitude. An origin taken
        from the fix moves with it horizontally (it is the ground below the vehicle, not the antenna)."""
        gps_arm, sonar_arm = self.ekf.options.gps_offset_frd_m, self.ekf.options.sonar_offset_frd_m
        if not any(gps_arm) and not any(sonar_arm):
            return pos
        c_bn = quat_to_dcm(q)
        pos = pos.copy()
        if any(gps_arm):
            arm_ned = c_bn @ np.asarray(gps_arm, dtype=float)
            if derived_origin:
                lat, lon, _ = ned_to_geodetic(self.origin, np.array([-arm_ned[0], -arm_ned[1], 0.0]))
                self.origin = GeoOrigin(lat, lon, self.origin.alt_m)
            else:
                pos[0:2] -= arm_ned[0:2]
            if self._start_height_from_sonar is None:
                pos[2] -= arm_ned[2]
        if any(sonar_arm) and self._start_height_from_sonar is not None:
            pos[2] -= (c_bn @ np.asarray(sonar_arm, dtype=float))[2]   # the sonar's height, not the IMU's
        return pos

    # -- fusion in priority order ----------------------------------------------------------------
    def _fuse_pending(self, sample: ImuSample) -> None:
        ekf = self.ekf
        for fix in self._gps:
            pos = geodetic_to_ned(self.origin, fix.lat_deg, fix.lon_deg, fix.height_m)
            shift = self._history.shift_since(fix.t_us) if self.options.gps_delay_compensation else None
            if shift:
                pos = pos + shift[0:3]
            # model bias: the receiver's reported accuracy when it gives one; thesis: its R (4.1)
            r_pos = gps_position.noise_diag_from_accuracy(fix.h_acc_m, fix.v_acc_m, ekf.params) \
                if ekf.layout.has_bias else None
            self._report(ekf.fuse_gps_position(pos, fix.t_us, r_pos))
            if self.options.use_gps_velocity and ekf.layout.has_bias and fix.speed_m_s is not None:
                vel = velocity_from_rmc(fix.speed_m_s, math.radians(fix.course_deg or 0.0))
                if shift:
                    vel = vel + shift[3:5]
                r_vel = gps_velocity.noise_diag_from_accuracy(fix.speed_acc_m_s)
                self._report(ekf.fuse_gps_velocity(vel, fix.t_us, r_vel))
        self._gps.clear()
        for r in self._sonar:
            self._report(self._fuse_sonar(r))
        self._sonar.clear()
        t = sample.t_us
        if t >= self._next_mag_us:
            self._next_mag_us = t + round(1e6 / self.options.mag_rate_hz)
            if sample_checks.mag_ok(sample.mag_gauss):
                mag = np.array(sample.mag_gauss)
                scale = 1.0
                if ekf.layout.has_bias and self._mag_ref is not None:   # model bias: de-weight a disturbed field
                    scale = mag_yaw.disturbance_scale(*mag_yaw.field_magnitude_and_inclination(mag, ekf.x[6:10]),
                                                      *self._mag_ref)
                self._report(ekf.fuse_mag(mag, self.options.declination_rad, t, scale))
            else:
                self.stats.rejected_inputs += 1
        if t >= self._next_baro_us and self._ref_pressure_pa:
            self._next_baro_us = t + round(1e6 / self.options.baro_rate_hz)
            if sample_checks.pressure_ok(sample.pressure_pa):
                self._on_baro(sample.pressure_pa, t)
            else:
                self.stats.rejected_inputs += 1  # a negative pressure has no ISA height (a complex one)

    def _on_baro(self, pressure_pa: float, t: int) -> None:
        """Baro height: the stuck-sonar witness always; fused (model bias) above the sonar's range."""
        ekf = self.ekf
        h = height_above_reference(pressure_pa, self._ref_pressure_pa) + self._start_height_m
        if not math.isfinite(h):
            return
        smooth = self._baro_smooth_m
        self._baro_smooth_m = h if smooth is None else smooth + BARO_SMOOTH_GAIN * (h - smooth)
        sonar_fresh = self._last_valid_range_us is not None and t - self._last_valid_range_us <= SONAR_FRESH_US
        if sonar_fresh:
            moving = not self._stuck.constant_since(self._last_valid_range_us - BARO_OFFSET_MOVING_US)
            if self._last_fused_sonar_us is not None and self._sonar_gated_since_us is None and moving:
                # the sonar holds the height: keep the baro's offset to it for a seamless handover
                self._baro_offset_m += BARO_OFFSET_GAIN * (-float(ekf.x[2]) - h - self._baro_offset_m)
            return
        if self.options.use_baro and ekf.layout.has_bias:
            self._report(ekf.fuse_baro(h + self._baro_offset_m, t))

    def _sonar_cos_tilt(self) -> float:
        """cos φ cos θ of the estimate when the sonar model corrects for tilt (as the Ekf does), else 1."""
        o = self.ekf.options
        if not (o.sonar_tilt_correct if o.sonar_tilt_correct is not None else o.model == "bias"):
            return 1.0
        w, x, y, z = self.ekf.x[6:10].tolist()
        return w * w - x * x - y * y + z * z

    def _fuse_sonar(self, r: RangeSample) -> FusionStatus:
        """Fuse one reading; reset the height to it when the gate would refuse it for good."""
        ekf = self.ekf
        cos_tilt = self._sonar_cos_tilt()
        z = r.range_m
        t_us = r.t_us - r.t_us % 1000
        if self.options.gps_delay_compensation:
            # the reading is ~100 ms old (ranging + the next poll): move it to now like a GPS fix
            z -= self._history.shift_since(t_us)[2] / cos_tilt
        status = ekf.fuse_sonar(z, t_us)
        if status.fused:
            self._last_fused_sonar_us, self._sonar_gated_since_us, self._sonar_returned = t_us, None, False
            return status
        if status.reason != "gate":
            return status
        if self._sonar_gated_since_us is None:
            self._sonar_gated_since_us = t_us
        away = self._sonar_returned or self._last_fused_sonar_us is None
        timed_out = (t_us - self._sonar_gated_since_us >= SONAR_GATE_TIMEOUT_US
                     and not self._stuck.constant_since(self._sonar_gated_since_us))
        if away or timed_out:
            ekf.reset_down(-z * cos_tilt, ekf.params.sonar_sigma_m, f"height reset to sonar {r.range_m:.2f} m")
            self.stats.sonar_resets += 1
            self._last_fused_sonar_us, self._sonar_gated_since_us = t_us, None
            self._sonar_returned = False
        return status

    def _report(self, status: FusionStatus) -> None:
        self.stats.statuses[status.sensor] = status
        if self.on_status is not None:
            self.on_status(status)
