"""The update functions against the textbook Joseph form (I − K H) P (I − K H)ᵀ + K R Kᵀ."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavnav.estimator import kalman
from mavnav.estimator.small_gain import gain_terms


def random_problem(seed: int, n: int, m: int):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    P = A @ A.T + 0.1 * np.eye(n)
    P = 0.5 * (P + P.T)
    H = rng.normal(size=(m, n))
    R = np.diag(rng.uniform(0.1, 2.0, size=m))
    return rng.normal(size=n), P, H, R, rng.normal(size=m)


def textbook(x, P, H, R, y, frozen):
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    if frozen is not None:
        K[frozen] = 0.0
    L = np.eye(len(x)) - K @ H
    return x + K @ y, L @ P @ L.T + K @ R @ K.T


@pytest.mark.parametrize("frozen", [None, slice(6, 10)])
@pytest.mark.parametrize("m", [1, 2, 3])
@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_updates_equal_textbook_joseph_for_any_gain(frozen, m, seed):
    x, P, H, R, y = random_problem(seed, 16, m)
    x_ref, P_ref = textbook(x, P, H, R, y, frozen)
    if m == 1:
        hp = H[0] @ P
        x_new, P_new = kalman.joseph_update_scalar(x, P, float(y[0]), hp, float(hp @ H[0] + R[0, 0]), frozen)
    else:
        HP, HPH = kalman.projected_covariance(P, H)
        S = HPH + R
        G, S_half, nis, s_diag = gain_terms(HPH.tolist(), np.diagonal(R).tolist(), tuple(y), frozen is None)
        assert nis == pytest.approx(float(y @ np.linalg.inv(S) @ y), rel=1e-9)
        np.testing.assert_allclose(s_diag, np.diagonal(S), rtol=1e-14)
        np.testing.assert_allclose(G[m], np.linalg.inv(S) @ y, rtol=1e-9, atol=1e-12)
        if frozen is None:   # G[:m] = Lᵀ with L Lᵀ = Joseph's kernel, equal to S⁻¹ up to rounding
            np.testing.assert_allclose(G[:m].T @ G[:m], np.linalg.inv(S), rtol=1e-9, atol=1e-12)
            assert S_half is None
        else:
            np.testing.assert_allclose(G[:m], np.linalg.inv(S), rtol=1e-9, atol=1e-12)
            np.testing.assert_allclose(2 * S_half, S, rtol=1e-12, atol=1e-12)
            np.testing.assert_array_equal(S_half, S_half.T)   # built from one triangle
        x_new, P_new = kalman.joseph_update(x, P, HP, G, S_half, frozen)
    scale = np.abs(P).max()
    np.testing.assert_allclose(x_new, x_ref, rtol=1e-9, atol=1e-9 * np.abs(x_ref).max())
    np.testing.assert_allclose(P_new, P_ref, rtol=1e-8, atol=1e-10 * scale)
    np.testing.assert_array_equal(P_new, P_new.T)          # symmetric bit for bit
    if frozen is not None:
        np.testing.assert_array_equal(x_new[frozen], x[frozen])


def test_selection_is_found_only_for_signed_unit_rows_of_consecutive_states():
    H = np.zeros((3, 16))
    H[0, 0] = H[1, 1] = H[2, 2] = 1.0
    assert kalman.selection_of(H) == (slice(0, 3), 1.0)
    h = np.zeros((1, 10))
    h[0, 2] = -1.0
    assert kalman.selection_of(h) == (slice(2, 3), -1.0)
    for r, c, v in ((0, 4, 1.0), (1, 1, 2.0), (2, 2, -1.0)):
        G = H.copy()
        G[r, c] = v
        assert kalman.selection_of(G) is None
    swapped = H[[1, 0, 2]]
    assert kalman.selection_of(swapped) is None


def test_selected_rows_with_the_sign_on_the_innovation_equal_the_dense_update():
    x, P, _, R, y = random_problem(3, 10, 1)
    H = np.zeros((1, 10))
    H[0, 2] = -1.0
    s = float(P[2, 2] + R[0, 0])
    dense = kalman.joseph_update_scalar(x, P, float(y[0]), H[0] @ P, s)
    selected = kalman.joseph_update_scalar(x, P, -float(y[0]), P[2], s)
    np.testing.assert_allclose(selected[0], dense[0], rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(selected[1], dense[1], rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize("S", [[[1.0, 2.0], [2.0, 1.0]], [[1.0, 0, 0], [0, -1.0, 0], [0, 0, 1.0]],
                               [[float("nan"), 0, 0], [0, 1.0, 0], [0, 0, 1.0]], [[0.0, 0.0], [0.0, 0.0]]])
def test_gain_terms_refuse_a_matrix_that_is_not_positive_definite(S):
    for free in (True, False):
        assert gain_terms(S, [0.0] * len(S), (0.0,) * len(S), free) is None


@pytest.mark.parametrize("m", [2, 3])
def test_a_nearly_singular_S_falls_back_to_the_general_form_not_to_a_reset(m):
    rng = np.random.default_rng(m)
    fallbacks = 0
    for _ in range(400):
        Q, _ = np.linalg.qr(rng.normal(size=(m, m)))
        S = (Q * np.r_[1.0, 10.0 ** rng.uniform(-16, -10, size=m - 1)]) @ Q.T
        S = 0.5 * (S + S.T)
        y = tuple(rng.normal(size=m))
        general = gain_terms(S.tolist(), [0.0] * m, y, False)
        if general is None:
            continue                      # not positive definite even to Sylvester: a real divergence
        free = gain_terms(S.tolist(), [0.0] * m, y, True)
        assert free is not None           # positive definite S is never reported as divergence
        if free[1] is not None:           # Joseph's kernel lost definiteness to rounding
            fallbacks += 1
            np.testing.assert_array_equal(free[0], general[0])
            np.testing.assert_array_equal(free[1], general[1])
    assert fallbacks > 0                  # the case was exercised
