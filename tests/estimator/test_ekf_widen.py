"""Ekf.widen: the filter becomes at least as uncertain as asked, and no more."""

import math

import numpy as np
import pytest

from mavnav.estimator.ekf import Ekf, EkfOptions
from mavnav.estimator.quaternion import quat_from_euler, quat_left_matrix
from mavnav.estimator.state import ERR_ATT, POS, QUAT, VEL


def attitude_variances(ekf: Ekf) -> np.ndarray:
    """Per attitude axis: body axes from the thesis's quaternion block, NED from model bias's δθ."""
    if ekf.layout.multiplicative:
        return np.diagonal(ekf.P)[ERR_ATT]
    xi = quat_left_matrix(ekf.x[QUAT])[:, 1:]
    return 4.0 * np.diagonal(xi.T @ ekf.P[QUAT, QUAT] @ xi)


def started(model: str = "bias") -> Ekf:
    ekf = Ekf(EkfOptions(model=model))
    ekf.initialize([1.0, 2.0, -3.0], [0.5, 0.0, 0.0], quat_from_euler(0.1, -0.2, 2.0))
    return ekf


@pytest.mark.parametrize("model", ["thesis", "bias"])
def test_widen_raises_each_variance_to_the_floor_and_keeps_p_valid(model):
    ekf = started(model)
    x0 = ekf.x.copy()
    ekf.widen(att_sigma_rad=0.4, vel_sigma_m_s=5.0, pos_sigma_m=20.0)
    np.testing.assert_allclose(np.diagonal(ekf.P)[POS], 400.0)
    np.testing.assert_allclose(np.diagonal(ekf.P)[VEL], 25.0)
    np.testing.assert_allclose(attitude_variances(ekf), 0.16, rtol=1e-9)
    np.testing.assert_array_equal(ekf.x, x0)                          # the state does not move
    np.testing.assert_allclose(ekf.P, ekf.P.T, atol=0)
    assert np.linalg.eigvalsh(ekf.P).min() > 0


def test_widen_never_shrinks_and_leaves_other_states_alone():
    ekf = started()
    before = ekf.P.copy()
    ekf.widen(att_sigma_rad=0.01, vel_sigma_m_s=0.01, pos_sigma_m=0.01)   # all below the initial σ
    np.testing.assert_array_equal(ekf.P, before)
    ekf.widen(vel_sigma_m_s=3.0)
    changed = np.argwhere(ekf.P != before)
    assert {int(i) for i, _ in changed} == {3, 4, 5} and math.isclose(ekf.P[4, 4], 9.0)
