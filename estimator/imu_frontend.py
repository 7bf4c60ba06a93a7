"""IMU front end: sensor-rate samples → delta angle / delta velocity at the filter rate.

At the sensor rate (819.2 Hz for the ADIS16407) the body rate and specific force are integrated
into a delta angle and a delta velocity with Savage's coning and sculling corrections (one
previous sample), expressed in the body frame at the start of the interval; when they span a
filter period (default 204.8 Hz = 819.2/4) they are handed to the EKF as their mean rate and mean
specific force over the interval, with the number of samples they average. This is ekf2's
down-sampler and ArduPilot's delta-angle front end: the covariance predict runs at the filter
rate, and the rotation within one interval is not lost.

A stream slower than the filter rate (a log's 25 Hz snapshots, PX4's integrated
``sensor_combined`` at its own rate) takes the same path one sample per interval, with its own
dt. There the rectangle rule's own error is not negligible: over one interval the rate changes by
``Δω`` and integrating the sample as constant misses about ``½ Δω`` of mean rate (``½ Δf`` of mean
specific force). That discretisation error is reported per axis as extra input variance
``(½ Δω)²``, ``(½ Δf)²`` so the filter's covariance knows what the data cannot tell it (on the
ArduCopter 25 Hz log it takes roll/pitch from 4.1° to 1.8° RMS against EKF3). At the sensor rate
it is ~1e-6 of the noise and is not added.

Pure arithmetic with a small state (the partial sums); no clock, no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mavnav.estimator.imu_rate import MAX_ROTATION_PER_SAMPLE_RAD

DEFAULT_FILTER_RATE_HZ = 204.8
WARN_AFTER_SAMPLES = 200          # the rate warning needs this many samples to judge
WARN_FRACTION = 0.05              # …and this fraction of them rotating more than the limit


@dataclass(frozen=True, slots=True)
class DeltaImu:
    """One filter-rate IMU input.

    Attributes
    ----------
    t_us : time of the last sample in the interval, µs
    dt_s : interval, s
    gyro_rad_s : mean body rate over the interval (delta angle / dt, coning included), rad/s, FRD
    accel_m_s2 : mean specific force (delta velocity / dt, sculling included), m/s², FRD at the start
    samples : number of sensor samples averaged (the input noise variance divides by it)
    extra_gyro_var, extra_accel_var : per-axis discretisation variance to add, (rad/s)², (m/s²)²;
        None at the sensor rate
    """

    t_us: int
    dt_s: float
    gyro_rad_s: tuple[float, float, float]
    accel_m_s2: tuple[float, float, float]
    samples: int
    extra_gyro_var: tuple[float, float, float] | None = None
    extra_accel_var: tuple[float, float, float] | None = None


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


class ImuFrontEnd:
    """Accumulates sensor samples; :meth:`add` returns a :class:`DeltaImu` when an interval is full."""

    def __init__(self, filter_rate_hz: float = DEFAULT_FILTER_RATE_HZ) -> None:
        if not filter_rate_hz > 0:
            raise ValueError(f"filter rate {filter_rate_hz!r} Hz: expected > 0")
        self.filter_period_s = 1.0 / filter_rate_hz
        self.warning: str | None = None     # set once when the stream is too slow for its motion
        self._fast = 0
        self._seen = 0
        self._seen_s = 0.0
        self._warned = False
        self._prev_sample: tuple | None = None   # (gyro, accel) of the last sample, for low-rate Δω
        self.reset()

    def reset(self) -> None:
        """Drop a partial interval (after a gap or a filter restart)."""
        self._alpha = (0.0, 0.0, 0.0)     # Σ Δθ
        self._beta = (0.0, 0.0, 0.0)      # coning
        self._upsilon = (0.0, 0.0, 0.0)   # Σ Δv
        self._scul = (0.0, 0.0, 0.0)      # sculling
        self._dth_prev = (0.0, 0.0, 0.0)
        self._dv_prev = (0.0, 0.0, 0.0)
        self._dt = 0.0
        self._n = 0

    def add(self, t_us: int, gyro_rad_s, accel_m_s2, dt_s: float) -> DeltaImu | None:
        """One sensor sample valid over the ``dt_s`` before ``t_us``; a DeltaImu when an interval is full."""
        g = (float(gyro_rad_s[0]), float(gyro_rad_s[1]), float(gyro_rad_s[2]))
        f = (float(accel_m_s2[0]), float(accel_m_s2[1]), float(accel_m_s2[2]))
        self._judge_rate(g, dt_s)
        prev, self._prev_sample = self._prev_sample, (g, f)
        if self._n == 0 and dt_s >= 0.5 * self.filter_period_s:
            # slower than (or about) the filter rate: one sample per interval, with its own dt
            extra_g = extra_f = None
            if dt_s > 1.5 * self.filter_period_s and prev is not None:
                extra_g = tuple((0.5 * (a - b)) ** 2 for a, b in zip(g, prev[0], strict=True))
                extra_f = tuple((0.5 * (a - b)) ** 2 for a, b in zip(f, prev[1], strict=True))
            return DeltaImu(t_us, dt_s, g, f, 1, extra_g, extra_f)
        gx, gy, gz = g
        fx, fy, fz = f
        tx, ty, tz = gx * dt_s, gy * dt_s, gz * dt_s            # Δθ
        vx, vy, vz = fx * dt_s, fy * dt_s, fz * dt_s            # Δv
        a0, a1, a2 = self._alpha
        u0, u1, u2 = self._upsilon
        p0, p1, p2 = self._dth_prev
        q0, q1, q2 = self._dv_prev
        # Savage: β += ½ (α_prev + Δθ_prev/6) × Δθ;
        # sculling += ½ (α_prev + Δθ_prev/6) × Δv + ½ (υ_prev + Δv_prev/6) × Δθ
        # (unrolled scalar arithmetic: this runs at the sensor rate)
        c0, c1, c2 = a0 + p0 / 6.0, a1 + p1 / 6.0, a2 + p2 / 6.0
        d0, d1, d2 = u0 + q0 / 6.0, u1 + q1 / 6.0, u2 + q2 / 6.0
        b0, b1, b2 = self._beta
        self._beta = (b0 + 0.5 * (c1 * tz - c2 * ty), b1 + 0.5 * (c2 * tx - c0 * tz), b2 + 0.5 * (c0 * ty - c1 * tx))
        s0, s1, s2 = self._scul
        self._scul = (s0 + 0.5 * ((c1 * vz - c2 * vy) + (d1 * tz - d2 * ty)),
                      s1 + 0.5 * ((c2 * vx - c0 * vz) + (d2 * tx - d0 * tz)),
                      s2 + 0.5 * ((c0 * vy - c1 * vx) + (d0 * ty - d1 * tx)))
        self._alpha = (a0 + tx, a1 + ty, a2 + tz)
        self._upsilon = (u0 + vx, u1 + vy, u2 + vz)
        self._dth_prev, self._dv_prev = (tx, ty, tz), (vx, vy, vz)
        self._dt += dt_s
        self._n += 1
        if self._dt + 0.5 * dt_s < self.filter_period_s:
            return None
        return self._emit(t_us)

    def _emit(self, t_us: int) -> DeltaImu:
        alpha, upsilon, dt = self._alpha, self._upsilon, self._dt
        phi = tuple(alpha[i] + self._beta[i] for i in range(3))
        rot = _cross(alpha, upsilon)        # rotation of Σ Δv into the frame at the interval's start
        dv = tuple(upsilon[i] + 0.5 * rot[i] + self._scul[i] for i in range(3))
        n = self._n
        self.reset()
        return DeltaImu(t_us, dt, (phi[0] / dt, phi[1] / dt, phi[2] / dt), (dv[0] / dt, dv[1] / dt, dv[2] / dt), n)

    def _judge_rate(self, gyro, dt_s: float) -> None:
        """Warn once when ≥ 5 % of the samples rotate more than the limit between samples."""
        if self._warned:
            return
        self._seen += 1
        self._seen_s += dt_s
        if math.sqrt(gyro[0] ** 2 + gyro[1] ** 2 + gyro[2] ** 2) * dt_s > MAX_ROTATION_PER_SAMPLE_RAD:
            self._fast += 1
        if self._seen >= WARN_AFTER_SAMPLES and self._fast > WARN_FRACTION * self._seen:
            self._warned = True
            self.warning = (f"IMU at {self._seen / self._seen_s:.1f} Hz is too slow for the motion: {self._fast} of "
                            f"{self._seen} samples rotated more than {MAX_ROTATION_PER_SAMPLE_RAD} rad "
                            "between samples (the estimate will drift)")
