"""3-axis magnetometer fusion policy (model ``bias``, ``mag_fusion = "3axis"``), PX4 ekf2 style.

The math is in estimator/measurements/mag_field.py (``h = C_bn(q)ᵀ E + b``) and
mag_declination.py; this module holds what the filter does around it, as pure functions:

- the field states start (and restart after a divergence reset) from the first sample fused:
  ``E = C_bn(q) (m − b)``, with the covariance that this reset implies (E correlated with the
  attitude and the bias it was computed from), so the first updates see no false certainty;
- a disturbed field (motor currents, steel) shows as a magnitude or an inclination unlike the
  earth-field states: the sample's noise grows with the misfit and beyond the limits it is refused,
  with the same scale as the heading fusion's (estimator/measurements/mag_yaw.disturbance_scale),
  but measured against the learnt field and with the bias taken off;
- the heading the sample implies (tilt-compensated, bias removed) is tested against the yaw as the
  heading fusion tests it (:func:`heading_test`, 1 degree of freedom): a 3-vector gate alone lets a
  compass turned 40° through (its horizontal misfit spreads over three degrees of freedom, ~0.6 of
  the gate at 0.03 G), so it would neither be refused nor lower the ODOMETRY quality.

The compass-bias prior (``InitialSigmas.mag_bias_g``) is 5 mG: a calibrated compass (ArduPilot's
COMPASS_OFS, PX4's CAL_MAG*/EKF2_MAGBIAS_* already applied). With 20 mG the simulated circle
(seed 2, a compass without bias) converged to a wrong horizontal bias (43 mG at σ 3 mG) and a
0.024 rad/s gyro z bias, 15.6° yaw RMS: level flight observes the body-z bias and the down field
only as their sum, and a wide prior lets the pair trade against yaw in banked turns. ekf2 keeps
the bias from learning when it is not observable (heading fusion on the ground, EKF2_MAG_YAWLIM);
that gating is not built here.
"""

from __future__ import annotations

import math

import numpy as np

from mavnav.estimator.covariance import pose_covariance
from mavnav.estimator.lever_arm import rotated_arm
from mavnav.estimator.measurements import mag_declination, mag_field
from mavnav.estimator.measurements.mag_yaw import disturbance_scale, yaw_from_magnetometer
from mavnav.estimator.quaternion import euler_from_quat, quat_to_dcm, wrap_pi
from mavnav.estimator.state import EARTH_FIELD, ERR_ATT, ERR_EARTH_FIELD, ERR_MAG_BIAS, MAG_BIAS, QUAT

FIELD_MODEL, DECLINATION_MODEL = mag_field, mag_declination   # the measurement models the filter fuses


def skew(v: np.ndarray) -> np.ndarray:
    """``[v]×``, with ``[v]× u = v × u``."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def field_state_reset(x: np.ndarray, P: np.ndarray, mag_frd: np.ndarray, field_var_g2: float):
    """``(x⁺, P⁺)`` with the earth-field states set from one sample, fresh arrays.

    ``E = g(q, b) = C_bn(q) (m − b)``; every other state is kept. Linearised over the error state
    (P's δθ is a NED rotation, estimator/error_state.py: ``δE = −[E]× δθ − C δb``),
    ``P⁺ = G P Gᵀ + C R Cᵀ`` where G is the identity except δE's rows, ``[−[E]×, −C, 0]``, and R
    the sample's noise (``field_var_g2`` per axis, G²).
    """
    m = np.asarray(mag_frd, dtype=float) - x[MAG_BIAS]
    c_bn = quat_to_dcm(x[QUAT])
    earth = c_bn @ m
    G = np.eye(P.shape[0])
    G[ERR_EARTH_FIELD] = 0.0
    G[ERR_EARTH_FIELD, ERR_ATT] = -skew(earth)
    G[ERR_EARTH_FIELD, ERR_MAG_BIAS] = -c_bn
    x_new = x.copy()
    x_new[EARTH_FIELD] = earth
    P_new = G @ P @ G.T
    P_new[ERR_EARTH_FIELD, ERR_EARTH_FIELD] += field_var_g2 * (c_bn @ c_bn.T)
    return x_new, 0.5 * (P_new + P_new.T)


def _magnitude_and_inclination(field_ned: np.ndarray) -> tuple[float, float]:
    return float(np.linalg.norm(field_ned)), math.atan2(float(field_ned[2]), math.hypot(*field_ned[:2]))


def field_misfit_scale(x: np.ndarray, mag_frd: np.ndarray) -> float:
    """Factor on the sample's noise for its misfit to the earth-field states; ``inf``: refuse it."""
    m = np.asarray(mag_frd, dtype=float) - x[MAG_BIAS]
    measured = rotated_arm(x[QUAT], m)[0]
    return disturbance_scale(*_magnitude_and_inclination(measured), *_magnitude_and_inclination(x[EARTH_FIELD]))


def heading_test(x: np.ndarray, P: np.ndarray, mag_frd: np.ndarray, declination_rad: float,
                 heading_var_rad2: float) -> tuple[float, float]:
    """``(innovation rad, innovation variance rad²)`` of the heading the sample implies against the
    yaw state: the sample less the bias, tilt-compensated with the current roll/pitch."""
    roll, pitch, yaw = euler_from_quat(x[QUAT])
    measured = yaw_from_magnetometer(np.asarray(mag_frd, dtype=float) - x[MAG_BIAS], roll, pitch, declination_rad)
    return wrap_pi(measured - yaw), float(pose_covariance(x, P)[5, 5]) + heading_var_rad2
