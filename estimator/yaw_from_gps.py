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
from collections import deque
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

    Feed :meth:`add_specific_force` with every filter step's time and specific force in NED (from
    the filter's attitude) and :meth:`add_gps_velocity` with every fix's NED velocity at its valid
    time; each fix after the first closes one interval, and the steps whose time falls in it are
    averaged, so the two sides cover the same span even though a fix arrives its latency after
    its valid time (0.1 s of misalignment at a box corner, where the acceleration turns 90° in a
    few seconds, biased the fit by degrees in SITL). An interval spans at least ``min_interval_s``
    (fixes in between only extend it): differencing velocities 0.1 s apart turns a 0.1 m/s
    velocity noise into 1.4 m/s² of acceleration noise, more than a vehicle's manoeuvres; over
    0.5 s it is 0.28 m/s².

    The filter's yaw error changes while the window fills (its own updates correct it): each
    interval keeps the yaw the updates had turned by its end (``correction_rad``: the sum of the
    updates' yaw changes, not the vehicle's turning, which the NED vectors already carry), and
    :meth:`fit` turns every filter-side vector by the corrections made since, so the fit is the
    error of the present yaw, not the window's average.
    """

    def __init__(self, window_s: float = 10.0, min_interval_s: float = 0.5) -> None:
        self.window_s = window_s
        self.min_interval_s = min_interval_s
        self._pairs: list[tuple[float, np.ndarray, np.ndarray, float]] = []   # (t_end_s, a_gps, a_est, yaw)
        self._last_fix: tuple[float, np.ndarray] | None = None
        self._steps: deque[tuple[float, float, float, float]] = deque(maxlen=4096)   # (t_s, f_n, f_e, f_d)

    def add_specific_force(self, t_s: float, specific_force_ned_m_s2: np.ndarray) -> None:
        """One filter step's time (s, the middle of its interval) and specific force in NED, m/s²."""
        f = specific_force_ned_m_s2
        self._steps.append((t_s, float(f[0]), float(f[1]), float(f[2])))

    def _mean_force_until(self, t0_s: float, t1_s: float) -> np.ndarray | None:
        """The mean of the steps in ``(t0, t1]``; steps up to ``t1`` are used up."""
        n = e = d = 0.0
        count = 0
        while self._steps and self._steps[0][0] <= t1_s:
            t, fn, fe, fd = self._steps.popleft()
            if t > t0_s:
                n, e, d, count = n + fn, e + fe, d + fd, count + 1
        return np.array([n / count, e / count, d / count]) if count else None

    def add_gps_velocity(self, t_s: float, vel_ne_m_s: np.ndarray, correction_rad: float = 0.0,
                         max_interval_s: float = 1.0) -> None:
        """A fix's north/east velocity at its valid time ``t_s`` and the yaw correction so far;
        closes the interval since the last.

        An interval longer than ``max_interval_s`` (a GPS outage) is dropped, not averaged over."""
        v = np.asarray(vel_ne_m_s, dtype=float)[:2]
        if self._last_fix is not None:
            t0, v0 = self._last_fix
            dt = t_s - t0
            if 0.0 < dt < 0.99 * self.min_interval_s:     # (0.99: fixes at exactly that period)
                return                         # the interval goes on to a later fix
            force = self._mean_force_until(t0, t_s)
            if force is not None and 0.0 < dt <= max_interval_s:
                self._pairs.append((t_s, (v - v0) / dt, force, correction_rad))
        self._last_fix = (t_s, v)
        while self._pairs and self._pairs[0][0] <= t_s - self.window_s:
            self._pairs.pop(0)

    def fit(self, vel_sigma_m_s: float, correction_now_rad: float = 0.0) -> YawFit | None:
        """The fit of the filter's yaw of now (``correction_now_rad``: the correction so far); the
        GPS acceleration σ is ``vel_sigma·√2 / mean interval``."""
        if len(self._pairs) < 2:
            return None
        span = self._pairs[-1][0] - self._pairs[0][0]
        interval = span / (len(self._pairs) - 1)
        g = np.array([p[1] for p in self._pairs])
        f = np.array([p[2] for p in self._pairs])
        turn = correction_now_rad - np.array([p[3] for p in self._pairs])
        c, s = np.cos(turn), np.sin(turn)
        f = np.column_stack((c * f[:, 0] - s * f[:, 1], s * f[:, 0] + c * f[:, 1], f[:, 2]))
        return fit_yaw_error(g, f[:, 0:2], vel_sigma_m_s * math.sqrt(2.0) / interval)

    def clear(self) -> None:
        """Forget the window (after a yaw reset the filter's side is in another frame)."""
        self._pairs.clear()
