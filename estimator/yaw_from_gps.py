"""Yaw from GPS velocity and the accelerometer, for a flight whose magnetometer cannot be used.

Why: a multirotor's heading is not its course (it can fly sideways), so the GPS course alone is
no yaw. What ties yaw to the GPS is acceleration: the horizontal acceleration the GPS velocity
shows, in NED, is the accelerometer's specific force rotated into NED by the true attitude. Rotate
the specific force with the filter's attitude instead, and a yaw error ``δψ`` turns that
horizontal vector by ``δψ`` about the down axis: ``a_gps = R(δψ) a_est`` with
``R(ψ) = [[cos ψ, −sin ψ], [sin ψ, cos ψ]]``. Gravity has no horizontal component, so a small
tilt error only adds ``g·δtilt`` of noise to both sides alike. ekf2 (EKFGSF_yaw) and EKF3 reach
the same observability with a bank of small filters; over a window of intervals the least-squares
rotation has a closed form, and its uncertainty follows from how much the vehicle accelerated.

Pure functions and one small accumulator; the pipeline decides when a fit is used (policy apart).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class YawFit:
    """The rotation that best maps the filter's horizontal acceleration onto the GPS's."""

    yaw_error_rad: float           # add to the filter's yaw: ψ_true ≈ ψ_est + yaw_error_rad
    sigma_rad: float               # 1-σ of yaw_error_rad from the acceleration noise and excitation
    excitation_m2_s4: float        # Σ |a_est|² over the window: how much the vehicle accelerated
    residual_rms_m_s2: float       # RMS of a_gps − R a_est after the fit: small if the model holds
    intervals: int
    coherence: float               # |Σ R-aligned products| / √(Σ|a_est|² Σ|a_gps|²): 1 same signal, ~1/√N noise

    def usable(self, max_sigma_rad: float, min_coherence: float = 0.8) -> bool:
        """Whether the fit is a yaw: the vehicle accelerated, both sides saw the same motion."""
        return self.sigma_rad <= max_sigma_rad and self.coherence >= min_coherence


def fit_yaw_error(accel_gps_ne_m_s2: np.ndarray, accel_est_ne_m_s2: np.ndarray,
                  accel_sigma_m_s2: float) -> YawFit | None:
    """The least-squares yaw rotation between two sets of horizontal accelerations.

    Parameters
    ----------
    accel_gps_ne_m_s2 : ndarray, shape (N, 2)
        Horizontal acceleration from GPS velocity differences, north and east, m/s².
    accel_est_ne_m_s2 : ndarray, shape (N, 2)
        The specific force over the same intervals rotated to NED by the filter's attitude, north
        and east, m/s².
    accel_sigma_m_s2 : float
        1-σ noise of one GPS acceleration component (velocity σ·√2 / interval), m/s².

    Returns
    -------
    YawFit or None
        None when there is no interval or no horizontal acceleration at all.

    Minimising ``Σ |g_i − R(ψ) e_i|²`` gives ``ψ = atan2(Σ e×g, Σ e·g)``; the yaw noise is
    ``σ_a / √(Σ |e_i|²)``, the error of the rotation a tangential displacement of σ_a implies. σ_a
    is the larger of the one given and the fit's own residual per component: on a vibrating
    vehicle the accelerometer side is noisy too, and the residual shows it. Vibration alone on
    the ground also gives Σ|e|² > 0, so a fit is a yaw only if it is coherent (:meth:`YawFit.usable`).
    """
    g = np.asarray(accel_gps_ne_m_s2, dtype=float).reshape(-1, 2)
    e = np.asarray(accel_est_ne_m_s2, dtype=float).reshape(-1, 2)
    if g.shape != e.shape or len(g) == 0:
        return None
    excitation = float(np.sum(e * e))
    if not excitation > 0.0:
        return None
    cross = float(np.sum(e[:, 0] * g[:, 1] - e[:, 1] * g[:, 0]))
    dot = float(np.sum(e[:, 0] * g[:, 0] + e[:, 1] * g[:, 1]))
    psi = math.atan2(cross, dot)
    c, s = math.cos(psi), math.sin(psi)
    rotated = np.column_stack((c * e[:, 0] - s * e[:, 1], s * e[:, 0] + c * e[:, 1]))
    residual = float(np.sqrt(np.mean(np.sum((g - rotated) ** 2, axis=1))))
    sigma_a = max(accel_sigma_m_s2, residual / math.sqrt(2.0))
    power_gps = float(np.sum(g * g))
    coherence = math.hypot(cross, dot) / math.sqrt(excitation * power_gps) if power_gps > 0.0 else 0.0
    return YawFit(psi, sigma_a / math.sqrt(excitation), excitation, residual, len(g), coherence)


class AccelPairWindow:
    """Pairs of (GPS, filter) horizontal accelerations over the last ``window_s`` of fixes.

    Feed :meth:`add_specific_force` with every IMU sample's specific force in NED (from the
    filter's attitude) and :meth:`add_gps_velocity` with every fix's NED velocity at its valid
    time; each fix after the first closes one interval. IMU samples are averaged per interval by
    time, so the two sides cover the same span.
    """

    def __init__(self, window_s: float = 10.0) -> None:
        self.window_s = window_s
        self._pairs: list[tuple[float, np.ndarray, np.ndarray]] = []    # (t_end_s, a_gps, a_est)
        self._last_fix: tuple[float, np.ndarray] | None = None
        self._sum_ne = np.zeros(2)
        self._samples = 0

    def add_specific_force(self, specific_force_ned_m_s2: np.ndarray) -> None:
        """One IMU sample's specific force in NED, m/s² (only north and east are used)."""
        self._sum_ne[0] += specific_force_ned_m_s2[0]
        self._sum_ne[1] += specific_force_ned_m_s2[1]
        self._samples += 1

    def add_gps_velocity(self, t_s: float, vel_ne_m_s: np.ndarray, max_interval_s: float = 1.0) -> None:
        """A fix's north/east velocity at its valid time ``t_s``; closes the interval since the last.

        An interval longer than ``max_interval_s`` (a GPS outage) is dropped, not averaged over."""
        v = np.asarray(vel_ne_m_s, dtype=float)[:2]
        if self._last_fix is not None and self._samples:
            t0, v0 = self._last_fix
            dt = t_s - t0
            if 0.0 < dt <= max_interval_s:
                self._pairs.append((t_s, (v - v0) / dt, self._sum_ne / self._samples))
        self._last_fix = (t_s, v)
        self._sum_ne = np.zeros(2)
        self._samples = 0
        while self._pairs and self._pairs[0][0] <= t_s - self.window_s:
            self._pairs.pop(0)

    def fit(self, vel_sigma_m_s: float) -> YawFit | None:
        """The yaw fit over the window; the GPS acceleration σ is ``vel_sigma·√2 / mean interval``."""
        if len(self._pairs) < 2:
            return None
        span = self._pairs[-1][0] - self._pairs[0][0]
        interval = span / (len(self._pairs) - 1)
        g = np.array([p[1] for p in self._pairs])
        e = np.array([p[2] for p in self._pairs])
        return fit_yaw_error(g, e, vel_sigma_m_s * math.sqrt(2.0) / interval)

    def clear(self) -> None:
        """Forget the window (after a yaw reset the filter's side is in another frame)."""
        self._pairs.clear()
