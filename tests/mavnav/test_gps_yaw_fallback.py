"""When the pipeline resets the yaw to the GPS-acceleration fit (mavnav/gps_yaw_fallback.py)."""

import math

import numpy as np

from mavnav.estimator.quaternion import quat_from_euler, quat_to_dcm
from mavnav.gps_yaw_fallback import GpsYawFallback, GpsYawOptions

G_NED = np.array([0.0, 0.0, 9.80665])
TRUE_YAW = math.radians(30.0)


def fly(fallback: GpsYawFallback, filter_yaw_deg: float, seconds: float, mag_every_s: float | None,
        t0_s: float = 0.0, apply: bool = True):
    """A weaving vehicle whose filter holds ``filter_yaw_deg`` (true 30°) until a decision turns it
    (``apply``); the decisions made."""
    rng = np.random.default_rng(2)
    q_true, q_filter = quat_from_euler(0.0, 0.0, TRUE_YAW), quat_from_euler(0.0, 0.0, math.radians(filter_yaw_deg))
    decisions = []
    for k in range(round(seconds * 5)):                        # 5 Hz fixes, 50 filter steps between
        t_fix = t0_s + (k + 1) / 5
        for i in range(50):
            t = t_fix - 0.2 + (i + 0.5) * 0.004
            a_ned = np.array([2.0 * math.sin(0.9 * t), 1.5 * math.cos(0.6 * t), 0.0])
            f_body = quat_to_dcm(q_true).T @ (a_ned - G_NED)
            fallback.on_filter_step(round(t * 1e6), q_filter, f_body + rng.normal(0.0, 0.1, 3))
        if mag_every_s and k % round(mag_every_s * 5) == 0:
            fallback.on_mag_fused(round(t_fix * 1e6))
        v = np.array([2.0 * (1 - math.cos(0.9 * t_fix)) / 0.9, 1.5 * math.sin(0.6 * t_fix) / 0.6])
        d = fallback.on_gps_velocity(round(t_fix * 1e6), v + rng.normal(0.0, 0.03, 2), None)
        if d is not None:
            decisions.append((t_fix, d))
            if apply:
                filter_yaw_deg += math.degrees(d.yaw_change_rad)
                q_filter = quat_from_euler(0.0, 0.0, math.radians(filter_yaw_deg))
    return decisions


def test_a_heading_30_degrees_off_is_reset_once_and_the_compass_taken_out():
    fallback = GpsYawFallback()
    decisions = fly(fallback, 0.0, 25.0, mag_every_s=0.2)
    assert len(decisions) == 1
    t, d = decisions[0]
    assert abs(math.degrees(d.yaw_change_rad) - 30.0) < 3.0
    assert "compass disagrees" in d.reason and fallback.mag_excluded


def test_a_good_heading_is_left_alone_even_without_a_compass():
    fallback = GpsYawFallback()
    assert fly(fallback, 31.0, 20.0, mag_every_s=None) == []     # 1° off: within k σ
    assert fallback.last_fit.usable(math.radians(5.0))


def test_without_a_compass_a_smaller_error_is_reset_but_the_compass_is_not_blamed():
    fallback = GpsYawFallback(GpsYawOptions(min_error_deg=15.0))
    decisions = fly(fallback, 20.0, 30.0, mag_every_s=None)      # 10° off: below min_error, above k σ
    assert len(decisions) == 1
    t, d = decisions[0]
    assert "no magnetometer" in d.reason and not fallback.mag_excluded
    assert t >= 15.0                                            # not before no_mag_s + persist_s


def test_at_most_max_resets_a_flight():
    fallback = GpsYawFallback(GpsYawOptions(max_resets=2))
    total = 0
    for n in range(4):                                          # the filter keeps the wrong yaw
        total += len(fly(fallback, 0.0, 25.0, mag_every_s=0.2, t0_s=25.0 * n, apply=False))
    assert total == 2


def test_one_disagreeing_stretch_shorter_than_persist_s_is_not_a_reset():
    fallback = GpsYawFallback()
    assert fly(fallback, 0.0, 14.0, mag_every_s=0.2) == []     # fits usable from ≈ 5 s: 9 s of disagreement


def test_without_a_compass_at_start_the_first_usable_fit_aligns():
    fallback = GpsYawFallback()
    fallback.start_without_compass()
    decisions = fly(fallback, -60.0, 10.0, mag_every_s=None)
    assert len(decisions) == 1 and "no usable compass" in decisions[0][1].reason
    assert abs(math.degrees(decisions[0][1].yaw_change_rad) - 90.0) < 5.0
    assert fallback.resets == 0 and fallback.mag_excluded       # an alignment, not a reset
