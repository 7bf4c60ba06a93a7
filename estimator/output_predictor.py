"""Output-predictor arithmetic (pure functions): the present-time state from a delayed filter.

With delayed-horizon fusion the filter runs ``delay`` behind the present, where every
measurement has arrived and is fused at its own valid time (mavnav/fusion_horizon.py). What the
autopilot needs is the present: an output state propagated forward with the same IMU deltas, and
pulled towards the filter by a complementary correction each time the filter reaches the time of
a stored output. This is PX4 ekf2's output predictor (``calculateOutputStates`` /
``correctOutputStates``), with its gains:

- attitude: ``δθ_corr = e_θ · 0.5 dt_avg / max(delay, dt_avg)`` added to every following delta
  angle, ``e_θ`` the rotation from the output's attitude at the filter's time to the filter's
  (EKF2's damping ratio ≈ 0.7 at any delay);
- velocity and position: ``c = e · k + Σe · k² · 0.1`` with ``k = dt_avg / clip(τ, dt_avg, 10 s)``
  (EKF2_TAU_VEL, EKF2_TAU_POS, 0.25 s by default), added to every stored output, so that the
  correction reaches the present without waiting a delay.

The propagation is the filter's own strapdown (estimator/predict.py: ``p ← p + v dt``,
``v ← v + (R(q) f + gⁿ) dt``, ``q ← q ⊗ Δq(ω dt)``, biases subtracted) rather than ekf2's
trapezoidal form, so that with no correction pending the output *is* the filter's state
propagated forward, to rounding (tests/estimator/test_output_predictor.py). Quaternions are
Hamilton, scalar first, body FRD → NED; all vectors are plain 3-sequences of floats.
"""

from __future__ import annotations

import math

from mavnav.estimator.conventions import STANDARD_GRAVITY_M_S2

MAX_TAU_S = 10.0          # ekf2's upper clip on the tracking time constants
INTEGRAL_WEIGHT = 0.1     # ekf2's weight of the integral term (× gain²)


def propagate(q, v_ned_m_s, p_ned_m, gyro_rad_s, accel_m_s2, dt_s: float, gyro_bias_rad_s, accel_bias_m_s2,
              angle_corr_rad) -> tuple[list[float], list[float], list[float]]:
    """One strapdown step of the output state.

    Parameters
    ----------
    q : attitude quaternion (w, x, y, z), body FRD → NED
    v_ned_m_s, p_ned_m : velocity (m/s) and position (m), NED
    gyro_rad_s, accel_m_s2 : mean body rate (rad/s) and specific force (m/s²) over ``dt_s``, FRD
    dt_s : the interval, s
    gyro_bias_rad_s, accel_bias_m_s2 : the filter's bias estimates, subtracted from the inputs
    angle_corr_rad : attitude tracking correction added to the delta angle, rad (body FRD)

    Returns
    -------
    (q, v, p) after the step; q normalised.
    """
    w, qx, qy, qz = q
    ax, ay, az = (a - b for a, b in zip(accel_m_s2, accel_bias_m_s2, strict=True))
    px, py, pz = ((g - b) * dt_s + c for g, b, c in zip(gyro_rad_s, gyro_bias_rad_s, angle_corr_rad, strict=True))
    # v and p with the attitude at the start of the step, as the filter's predict does
    ww, xx, yy, zz = w * w, qx * qx, qy * qy, qz * qz
    xy, xz, yz, wx, wy, wz = qx * qy, qx * qz, qy * qz, w * qx, w * qy, w * qz
    fn = (ww + xx - yy - zz) * ax + 2 * (xy - wz) * ay + 2 * (xz + wy) * az
    fe = 2 * (xy + wz) * ax + (ww - xx + yy - zz) * ay + 2 * (yz - wx) * az
    fd = 2 * (xz - wy) * ax + 2 * (yz + wx) * ay + (ww - xx - yy + zz) * az + STANDARD_GRAVITY_M_S2
    vn, ve, vd = v_ned_m_s
    p = [p_ned_m[0] + vn * dt_s, p_ned_m[1] + ve * dt_s, p_ned_m[2] + vd * dt_s]
    v = [vn + fn * dt_s, ve + fe * dt_s, vd + fd * dt_s]
    angle = math.sqrt(px * px + py * py + pz * pz)
    c = math.cos(angle / 2)
    s = math.sin(angle / 2) / angle if angle > 1e-12 else 0.5
    dw, dx, dy, dz = c, s * px, s * py, s * pz
    q_new = [w * dw - qx * dx - qy * dy - qz * dz, w * dx + qx * dw + qy * dz - qz * dy,
             w * dy - qx * dz + qy * dw + qz * dx, w * dz + qx * dy - qy * dx + qz * dw]
    inv = 1.0 / math.sqrt(sum(e * e for e in q_new))
    return [e * inv for e in q_new], v, p


def attitude_error_rad(q_filter, q_output) -> list[float]:
    """Rotation vector (rad, body FRD) that takes the output's attitude to the filter's.

    ``q_e = q_filter⁻¹ ⊗ q_output`` (normalised); the error is ``−2 sign(q_e,w) q_e,xyz``, ekf2's
    small-angle form, so that adding a fraction of it to the output's next delta angles turns the
    output towards the filter.
    """
    fw, fx, fy, fz = q_filter
    ow, ox, oy, oz = q_output
    ew = fw * ow + fx * ox + fy * oy + fz * oz              # conj(q_filter) ⊗ q_output
    ex = fw * ox - fx * ow - fy * oz + fz * oy
    ey = fw * oy + fx * oz - fy * ow - fz * ox
    ez = fw * oz - fx * oy + fy * ox - fz * ow
    scale = (-2.0 if ew >= 0.0 else 2.0) / math.sqrt(ew * ew + ex * ex + ey * ey + ez * ez)
    return [scale * ex, scale * ey, scale * ez]


def tracking_gains(dt_avg_s: float, delay_s: float, vel_tau_s: float, pos_tau_s: float) -> tuple[float, float, float]:
    """ekf2's (attitude, velocity, position) tracking gains, dimensionless per correction.

    ``dt_avg_s``: mean interval between corrections (the filter's predict period), s;
    ``delay_s``: present time minus the filter's time, s; ``vel_tau_s``, ``pos_tau_s``: the
    velocity and position tracking time constants, s (clipped to ``[dt_avg_s, 10 s]``).
    """
    att = 0.5 * dt_avg_s / max(delay_s, dt_avg_s)
    vel = dt_avg_s / min(max(vel_tau_s, dt_avg_s), MAX_TAU_S)
    pos = dt_avg_s / min(max(pos_tau_s, dt_avg_s), MAX_TAU_S)
    return att, vel, pos


def pi_correction(error, integral, gain: float) -> tuple[list[float], list[float]]:
    """``(correction, new integral)``: ``c = e k + (Σe + e) k² · 0.1`` per axis (units of ``error``)."""
    integral = [i + e for i, e in zip(integral, error, strict=True)]
    k2 = gain * gain * INTEGRAL_WEIGHT
    return [e * gain + i * k2 for e, i in zip(error, integral, strict=True)], integral
