"""Shared helpers for the estimator tests: random states and central-difference Jacobians."""

from __future__ import annotations

import numpy as np

from mavnav.estimator import error_state

G = 9.80665
DT = 1.0 / 819.2
REST_ACCEL = np.array([0.0, 0.0, -G])


def random_state(rng: np.random.Generator, n: int) -> np.ndarray:
    x = rng.normal(size=n)
    x[0:3] *= 50.0
    x[3:6] *= 5.0
    x[6:10] /= np.linalg.norm(x[6:10])
    if n > 10:
        x[10:13] *= 0.01
        x[13:16] *= 0.1
    return x


def numeric_jacobian(f, x0: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """Central differences of ``f`` at ``x0``: columns ∂f/∂x_j."""
    cols = []
    for e in np.eye(len(x0)):
        cols.append((np.asarray(f(x0 + eps * e)) - np.asarray(f(x0 - eps * e))) / (2 * eps))
    return np.column_stack(cols)


def numeric_error_jacobian(f, x0: np.ndarray, eps: float = 1e-6, state_valued: bool = False) -> np.ndarray:
    """Central differences over model bias's error state: columns ∂f(x0 ⊞ δx)/∂δx_j (δθ a NED
    rotation, estimator/error_state.py). ``state_valued``: f returns a state, differenced by ⊟
    around ``f(x0)``, so the columns are ∂δx⁺/∂δx."""
    ref = f(x0) if state_valued else None

    def out(x):
        y = f(x)
        return error_state.difference(y, ref) if state_valued else np.asarray(y, dtype=float)

    cols = []
    for e in np.eye(len(x0) - 1):
        cols.append((out(error_state.injected(x0, eps * e)) - out(error_state.injected(x0, -eps * e))) / (2 * eps))
    return np.column_stack(cols)


def assert_spd(P: np.ndarray) -> None:
    np.testing.assert_array_equal(P, P.T)
    np.linalg.cholesky(P)  # raises LinAlgError unless positive definite
