"""IMU noise measured from the IMU's own samples: ArduPilot's VIBE, per axis, as a variance.

Why: a fixed accelerometer/gyro σ does not carry from one vehicle to another. The shared
ArduCopter flight and the PX4 hop differ ~30× in vibration (benchmarks/tune.md), more than any
preset differs from another, so a σ tuned on one is wrong on the other. What does carry is a
*scale* on noise the vehicle measures itself, as GPS noise already comes from the receiver's
reported accuracy: Q's input variance gets ``(k · σ_vib)²`` per sample, σ_vib this meter's
reading and k a dimensionless parameter (``EKF_VIBE_ACC``, ``EKF_VIBE_GYR``).

The meter is ArduPilot's vibration metric (AP_InertialSensor ``calc_vibration_and_clipping``:
a 5 Hz "floor" low-pass of each sample, then the square of the sample's difference from it
low-passed at 2 Hz; VIBE is its square root), one change: the difference is taken against the
floor *before* this sample updates it. ArduPilot runs it at the sensor's kHz rate, where the
two agree; on a log's 25 Hz snapshots the floor's step gain is 0.56 and the after-update
difference would be shrunk by (1 − 0.56), reading a fifth of the variance, so the scale would
differ by IMU rate. Before the update, white noise of variance σ² gives a difference of variance
σ²·2/(2 − α) (the floor's own variance is α/(2 − α)·σ², α its step gain), so the squared
difference is weighted by (1 − α/2): white noise then reads σ² at every rate, the per-sample
scatter about the slow motion, which is what Q's per-sample input variance means (thesis (4.2)).
Motion faster than 5 Hz counts as vibration too: the filter cannot follow it either.

The meter is fed only while a scale is above 0 (it costs a few µs a sample at 819.2 Hz): switched
on in flight, its reading builds up over about half a second (the 2 Hz low-pass).

Pure arithmetic on a small state, no clock, no I/O; fed at the sensor rate, read when the
front end hands a filter interval to the EKF.
"""

from __future__ import annotations

import math

FLOOR_CUTOFF_HZ = 5.0      # AP_INERTIAL_SENSOR_ACCEL_VIBE_FLOOR_FILT_HZ
VARIANCE_CUTOFF_HZ = 2.0   # AP_INERTIAL_SENSOR_ACCEL_VIBE_FILT_HZ


def lowpass_gain(cutoff_hz: float, dt_s: float) -> float:
    """Step gain α of a first-order low-pass (ArduPilot's LowPassFilter: α = dt / (dt + 1/(2π f_c)))."""
    return dt_s / (dt_s + 1.0 / (2.0 * math.pi * cutoff_hz))


class VibrationMeter:
    """Per-axis running variance of the accelerometer and gyro about their 5 Hz low-pass.

    Attributes
    ----------
    accel_var_m2_s4 : (3,) tuple, (m/s²)²; gyro_var_rad2_s2 : (3,) tuple, (rad/s)²
        The current readings (0 until the first sample after :meth:`reset`).
    """

    def __init__(self, floor_hz: float = FLOOR_CUTOFF_HZ, variance_hz: float = VARIANCE_CUTOFF_HZ) -> None:
        if not (floor_hz > 0 and variance_hz > 0):
            raise ValueError(f"cut-offs {floor_hz!r}, {variance_hz!r} Hz: expected > 0")
        self.floor_hz = floor_hz
        self.variance_hz = variance_hz
        self._gains_dt = math.nan
        self._a_floor = self._a_var = 0.0
        self._white = 1.0
        self.reset()

    def reset(self) -> None:
        """Forget the history (the next sample starts the floor)."""
        self._floor: list[float] | None = None     # gyro x, y, z then accel x, y, z
        self._var = [0.0] * 6

    @property
    def gyro_var_rad2_s2(self) -> tuple[float, float, float]:
        v = self._var
        return (v[0], v[1], v[2])

    @property
    def accel_var_m2_s4(self) -> tuple[float, float, float]:
        v = self._var
        return (v[3], v[4], v[5])

    def add(self, gyro_rad_s, accel_m_s2, dt_s: float) -> None:
        """One sensor sample (body rate rad/s, specific force m/s², FRD) valid over ``dt_s`` s."""
        sample = (float(gyro_rad_s[0]), float(gyro_rad_s[1]), float(gyro_rad_s[2]),
                  float(accel_m_s2[0]), float(accel_m_s2[1]), float(accel_m_s2[2]))
        floor = self._floor
        if floor is None:
            self._floor = list(sample)
            return
        if dt_s != self._gains_dt:              # a steady stream reuses them (this runs at the sensor rate)
            self._a_floor = lowpass_gain(self.floor_hz, dt_s)
            self._a_var = lowpass_gain(self.variance_hz, dt_s)
            self._white = 1.0 - 0.5 * self._a_floor     # white noise then reads its own variance
            self._gains_dt = dt_s
        a_floor, a_var, white, var = self._a_floor, self._a_var, self._white, self._var
        for i in range(6):
            d = sample[i] - floor[i]            # against the floor before this sample (module doc)
            floor[i] += a_floor * d
            var[i] += a_var * (white * d * d - var[i])

    def extra_variance(self, accel_scale: float, gyro_scale: float, samples: int,
                       extra_gyro_var=None, extra_accel_var=None):
        """Q's added input variance for one filter interval: ``(k σ_vib)² / n`` per axis.

        Parameters
        ----------
        accel_scale, gyro_scale : k for each sensor (dimensionless; 0 adds nothing)
        samples : n, the sensor samples the interval averages (the mean of n samples has 1/n of
            one sample's variance, as the front end's own noise)
        extra_gyro_var, extra_accel_var : (3,) variance already to be added, (rad/s)², (m/s²)², or None

        Returns
        -------
        (extra_gyro_var, extra_accel_var), each a (3,) tuple or the input unchanged (None stays
        None) when its scale is 0.
        """
        n = max(1, samples)
        if gyro_scale > 0.0:
            k = gyro_scale * gyro_scale / n
            base = extra_gyro_var if extra_gyro_var is not None else (0.0, 0.0, 0.0)
            extra_gyro_var = tuple(b + k * v for b, v in zip(base, self.gyro_var_rad2_s2, strict=True))
        if accel_scale > 0.0:
            k = accel_scale * accel_scale / n
            base = extra_accel_var if extra_accel_var is not None else (0.0, 0.0, 0.0)
            extra_accel_var = tuple(b + k * v for b, v in zip(base, self.accel_var_m2_s4, strict=True))
        return extra_gyro_var, extra_accel_var
