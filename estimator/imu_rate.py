"""Is an IMU stream fast enough for the motion it records? (pure, no I/O)

A strapdown filter integrates the body rate between samples as if it were constant. When the
rotation per sample interval gets large the unmodelled part (coning, and the motion that the
accelerometer snapshot misses) grows with its square, and the estimate diverges however the
filter is tuned: PX4's esc_status log carries sensor_combined at 8.6 Hz (one 4 ms average every
116 ms), where the 95th percentile of ``|ω|·Δt`` is 0.19 rad. ArduPilot's 25 Hz IMU log in
a gentle Loiter stays at 0.03 rad, PX4's 200 Hz log at 5e-5 rad.
"""

from __future__ import annotations

import numpy as np

MAX_ROTATION_PER_SAMPLE_RAD = 0.1     # 95th percentile of |ω|·Δt above which the warning is given
MIN_COVERAGE = 0.5                    # integrated IMU: fraction of each interval its sample averages


def rotation_per_sample_rad(t_us, gyro_rad_s, percentile: float = 95.0) -> float:
    """Percentile of ``|ω_k|·(t_k − t_{k−1})`` over a stream, rad (nan below two samples)."""
    t = np.asarray(t_us, dtype=float)
    g = np.asarray(gyro_rad_s, dtype=float).reshape(-1, 3)
    if len(t) < 2:
        return float("nan")
    return float(np.percentile(np.linalg.norm(g[1:], axis=1) * np.diff(t) / 1e6, percentile))


def rate_warning(t_us, gyro_rad_s, integral_dt_us=None) -> str | None:
    """One line saying why the IMU rate is too low for the motion, or None when it is not.

    ``integral_dt_us`` (PX4 ``gyro_integral_dt``) is the span each sample averages; a stream whose
    samples cover less than half of their intervals has gaps the filter cannot see.
    """
    t = np.asarray(t_us, dtype=float)
    if len(t) < 10:
        return None
    interval = float(np.median(np.diff(t)))
    rate = 1e6 / interval if interval > 0 else float("inf")
    rotation = rotation_per_sample_rad(t, gyro_rad_s)
    reasons = []
    if rotation > MAX_ROTATION_PER_SAMPLE_RAD:
        reasons.append(f"95% of samples rotate up to {rotation:.2f} rad between samples "
                       f"(> {MAX_ROTATION_PER_SAMPLE_RAD} rad)")
    if integral_dt_us is not None and len(integral_dt_us):
        coverage = float(np.median(integral_dt_us)) / interval
        if coverage < MIN_COVERAGE:
            reasons.append(f"each sample averages only {100 * coverage:.0f}% of its interval")
    if not reasons:
        return None
    return f"IMU at {rate:.1f} Hz is too slow for the motion in this log: " + "; ".join(reasons) + \
        " (propagation between samples will drift)"
