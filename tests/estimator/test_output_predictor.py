"""Output predictor (estimator/output_predictor.py, output_buffer.py): the present-time state from a
filter running a delay behind, as PX4 ekf2's calculateOutputStates/correctOutputStates."""

import math

import numpy as np
import pytest

from mavnav.estimator import output_predictor as op
from mavnav.estimator.ekf import Ekf
from mavnav.estimator.options import EkfOptions
from mavnav.estimator.output_buffer import OutputPredictor
from mavnav.estimator.quaternion import quat_from_euler, quat_multiply, quat_to_dcm

DT_S = 1 / 204.8


def _filter():
    ekf = Ekf(EkfOptions(model="bias"))
    ekf.initialize([1.0, -2.0, -3.0], [2.0, 1.0, -0.5], quat_from_euler(0.1, -0.05, 1.0),
                   gyro_bias=(0.01, -0.02, 0.005), accel_bias=(0.05, -0.03, 0.1))
    return ekf


def _deltas(n, seed=3):
    """``n`` (t_us, gyro rad/s, accel m/s², dt s): a turning, accelerating vehicle."""
    rng = np.random.default_rng(seed)
    return [(round((k + 1) * DT_S * 1e6), rng.normal(0.0, 0.5, 3).tolist(),
             (np.array([0.0, 0.0, -9.8]) + rng.normal(0.0, 1.0, 3)).tolist(), DT_S) for k in range(n)]


def test_with_no_correction_pending_the_present_is_the_delayed_state_propagated_forward():
    ekf = _filter()
    out = OutputPredictor()
    out.reset(0, ekf.x)
    deltas = _deltas(25)                          # ~0.12 s: a GPS delay's worth of IMU deltas
    for t, gyro, accel, dt in deltas:             # the output moves, the filter waits at the horizon
        out.predict(t, gyro, accel, dt, ekf.x)
    present = out.present_state(ekf.x)
    for t, gyro, accel, dt in deltas:             # the filter's own predict over the same deltas
        assert ekf.predict(gyro, accel, dt, t).ok
    assert present[0:10] == pytest.approx(ekf.x[0:10], abs=1e-9)
    assert np.abs(present[0:3] - _filter().x[0:3]).max() > 0.1      # it did move: not a trivial equality


def test_attitude_error_is_the_rotation_from_output_to_filter():
    q_filter = quat_from_euler(0.2, 0.1, -0.4)
    q_output = quat_multiply(q_filter, np.array([math.cos(0.005), math.sin(0.005), 0.0, 0.0]))  # +0.01 rad about x
    assert op.attitude_error_rad(q_filter, q_output) == pytest.approx([-0.01, 0.0, 0.0], abs=1e-6)
    assert op.attitude_error_rad(q_filter, -q_output) == pytest.approx([-0.01, 0.0, 0.0], abs=1e-6)  # sign of q


def test_gains_are_ekf2s():
    att, vel, pos = op.tracking_gains(0.005, 0.1, 0.25, 0.25)
    assert (att, vel, pos) == pytest.approx((0.025, 0.02, 0.02))
    assert op.tracking_gains(0.005, 0.0, 0.001, 20.0) == pytest.approx((0.5, 1.0, 0.0005))   # clipped
    correction, integral = op.pi_correction([1.0, 0.0, -2.0], [0.5, 0.0, 0.0], 0.1)
    assert integral == [1.5, 0.0, -2.0]
    assert correction == pytest.approx([0.1 + 1.5 * 0.001, 0.0, -0.2 - 2.0 * 0.001])


def test_corrections_pull_the_output_onto_the_filter_within_a_few_time_constants():
    """A filter at rest and an output started 1 m, 0.5 m/s and 3° away: the output follows the filter."""
    ekf = _filter()
    x = ekf.x.copy()
    x[3:6] = 0.0
    x[10:16] = 0.0
    wrong = x.copy()
    wrong[0] += 1.0
    wrong[4] += 0.5
    wrong[6:10] = quat_multiply(x[6:10], np.array([math.cos(0.026), 0.0, math.sin(0.026), 0.0]))
    out = OutputPredictor()
    out.reset(0, wrong)
    delay = 20
    at_rest_frd = (quat_to_dcm(x[6:10]).T @ np.array([0.0, 0.0, -9.80665])).tolist()   # specific force at rest
    for k in range(1, round(3.0 / DT_S)):
        t = round(k * DT_S * 1e6)
        out.predict(t, [0.0, 0.0, 0.0], at_rest_frd, DT_S, x)
        if k > delay:
            assert out.correct(round((k - delay) * DT_S * 1e6), x)
    present = out.present_state(x)
    assert abs(present[0] - x[0]) < 0.05 and abs(present[4]) < 0.05
    assert np.linalg.norm(op.attitude_error_rad(x[6:10], present[6:10])) < math.radians(0.2)
    assert out.tracking_error[2] < 0.05
