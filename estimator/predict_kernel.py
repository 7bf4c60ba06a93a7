"""The compiled predict kernel (numba; imported only by :mod:`mavnav.estimator.predict_compiled`).

Importing this module needs numba (the ``fast`` extra). Decorating compiles nothing: the
machine code is built, or loaded from numba's on-disk cache (``cache=True``), on the first call,
which :class:`~mavnav.estimator.predict_compiled.CompiledPropagator` makes when it is created.

The float arithmetic of f, A and W is :func:`mavnav.estimator.predict._step` itself, compiled:
one source for both paths, so they can differ only in the order of the covariance sums (and in
libm's cos/sin for the rare |ω dt| ≥ 1e-2).
"""

from __future__ import annotations

import numba
import numpy as np

from mavnav.estimator.predict import _step

step_compiled = numba.njit(cache=True)(_step)


@numba.njit(cache=True)
def predict_into(x, P, imu, dt_s, work, pattern):
    """One predict step: fills ``[A W]``'s changing entries in ``work`` and returns fresh ``(x⁻, P⁻)``.

    Parameters
    ----------
    x : state (n, or n + 1 with the nominal quaternion of model bias); P : (n, n) covariance (symmetric)
    imu : 6-tuple ``(ω̃ rad/s, f̃ m/s²)``, FRD; dt_s : step, s
    work : (n+1, n+m) floats: rows ``:n`` are ``M = [A W]`` with its constant entries, row n holds
        Q's diagonal in columns ``n:``
    pattern : ints ``[has_bias, k, the k flat indices in M of _step's values, then A's non-zeros
        row by row as CSR (n+1 row pointers, then the column of each), then W's the same way]``

    Few arguments on purpose: numba's call costs ~0.4 µs per argument here, more than the products.
    ``P⁻ = A P Aᵀ + W Q Wᵀ`` runs over M's non-zeros only (A is mostly the identity), upper
    triangle computed and mirrored, so P⁻ is exactly symmetric as the numpy path's ``½(P⁻ + P⁻ᵀ)`` is.
    """
    n = P.shape[0]
    width = work.shape[1]
    M = work[:n]
    has_bias = pattern[0] != 0
    k_vals = pattern[1]
    a_ptr = 2 + k_vals                 # CSR of A's non-zeros: n+1 row pointers, then their columns
    a_col = a_ptr + n + 1
    w_ptr = a_col + pattern[a_ptr + n]   # then W's, by their column in M (n and up)
    w_col = w_ptr + n + 1
    xs, vals = step_compiled(x, (imu[0], imu[1], imu[2]), (imu[3], imu[4], imu[5]), dt_s, has_bias)
    x_new = x.copy()                   # states beyond the model's own are constant
    for i in range(len(xs)):
        x_new[i] = xs[i]
    for k in range(k_vals):
        idx = pattern[2 + k]
        M[idx // width, idx % width] = vals[k]
    T = np.zeros((n, n))               # A P, row by row over A's non-zeros
    for i in range(n):
        for k in range(pattern[a_ptr + i], pattern[a_ptr + i + 1]):
            c = pattern[a_col + k]
            a = M[i, c]
            for j in range(n):
                T[i, j] += a * P[c, j]
    P_new = np.empty((n, n))
    for i in range(n):                 # P⁻ = T Aᵀ + W Q Wᵀ, j ≥ i
        for j in range(i, n):
            s = 0.0
            for k in range(pattern[a_ptr + j], pattern[a_ptr + j + 1]):
                c = pattern[a_col + k]
                s += T[i, c] * M[j, c]
            for k in range(pattern[w_ptr + j], pattern[w_ptr + j + 1]):
                c = pattern[w_col + k]
                s += M[i, c] * work[n, c] * M[j, c]
            P_new[i, j] = s
            P_new[j, i] = s
    return x_new, P_new
