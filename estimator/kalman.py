"""The measurement update as pure functions, in Joseph form for any gain.

Joseph form ``P⁺ = (I − K H) P⁻ (I − K H)ᵀ + K R Kᵀ`` multiplied out is
``P⁺ = P⁻ − K (H P⁻) − (H P⁻)ᵀ Kᵀ + K S Kᵀ`` with ``S = H P⁻ Hᵀ + R`` — the same expression for
*any* K, which matters because the thesis's option of leaving the quaternion out of
position/velocity updates (§4.4.1) zeroes rows of the optimal gain. With ``B = K (H P⁻ − ½ S Kᵀ)``
the three correction terms are exactly ``B + Bᵀ``, so

    P⁺ = P⁻ − (B + Bᵀ)

costs one n×n product and is symmetric bit for bit (``B_ij + B_ji`` and ``B_ji + B_ij`` are the same
IEEE sum) whenever P⁻ is: the symmetrisation is built in, no separate ``½(P + Pᵀ)`` pass is needed.
When no gain row is frozen the three terms are a symmetric product of one factor (rank 1 for a
scalar, see :func:`joseph_update_scalar`; rank m for a vector, see estimator/small_gain.py),
still Joseph's expression for the gain as computed. benchmarks/estimator_speed.py compares these
with the textbook evaluation; tests/estimator/test_kalman.py holds them to it.
"""

from __future__ import annotations

import math

import numpy as np


def projected_covariance(P: np.ndarray, H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(H P, H P Hᵀ)`` for a dense H; ``S`` adds R (estimator/small_gain.py adds its diagonal)."""
    HP = np.dot(H, P)
    return HP, np.dot(HP, H.T)


def selection_of(H: np.ndarray) -> tuple[slice, float] | None:
    """``(states, sign)`` if every row of H is ``sign · e_k`` for consecutive k, else None.

    Then ``H P`` is ``sign · P[states]`` and ``H P Hᵀ`` is ``P[states, states]``: no products at all.
    The updates below need no sign: they depend on ``(H P, y)`` only through products in which both
    change sign together, so ``(P[states], −y)`` gives the same ``x⁺, P⁺`` as ``(−P[states], y)``.
    """
    m = H.shape[0]
    cols = np.flatnonzero(H.any(axis=0))
    if len(cols) != m or not (np.diff(cols) == 1).all():
        return None
    sign = float(H[0, cols[0]])
    expected = np.zeros_like(H)
    expected[range(m), cols] = sign
    if abs(sign) != 1.0 or not np.array_equal(H, expected):
        return None
    return slice(int(cols[0]), int(cols[-1]) + 1), sign


def joseph_update(x: np.ndarray, P: np.ndarray, HP: np.ndarray, G: np.ndarray, S_half: np.ndarray | None,
                  frozen_rows: slice | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Vector update; returns fresh ``(x⁺, P⁺)``, P⁺ exactly symmetric if P is.

    Parameters
    ----------
    x : (n,) state; P : (n, n) covariance
    HP : (m, n) ``H P``
    G, S_half : from :func:`mavnav.estimator.small_gain.gain_terms` (``y = z − h(x⁻)``): with every state
        free, ``G = [Lᵀ; (S⁻¹y)ᵀ]`` and S_half None, so ``P⁺ = P − Fᵀ F`` with ``F = Lᵀ H P``
        (Joseph's form, see small_gain); otherwise ``G = [S⁻¹; (S⁻¹y)ᵀ]`` and ``½ S``
    frozen_rows : states the update must not change (their gain rows are zeroed); needs S_half
    """
    dot = np.dot                           # np.dot: ~0.2 µs less per call than @ at these sizes
    m = HP.shape[0]
    FD = dot(G, HP)                        # [Lᵀ H P; (K y)ᵀ] or [Kᵀ; (K y)ᵀ]: K = (H P)ᵀ S⁻¹
    if S_half is None:
        if frozen_rows is not None:
            raise ValueError("frozen gain rows need the general form (gain terms with free=False)")
        F = FD[:m]
        return x + FD[m], P - dot(F.T, F)  # F.T with F: one symmetric (syrk) product
    if frozen_rows is not None:
        FD[:, frozen_rows] = 0.0
    Kt = FD[:m]
    B = dot(Kt.T, HP - dot(S_half, Kt))    # K (H P − ½ S Kᵀ)
    return x + FD[m], P - (B + B.T)


def joseph_update_scalar(x: np.ndarray, P: np.ndarray, innovation: float, hp: np.ndarray, s: float,
                         frozen_rows: slice | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Scalar update with ``hp = H P`` as an (n,) vector and ``s = H P Hᵀ + R`` as a float.

    With every state free the gain is ``K = c·hp`` (c = 1/s as computed), and Joseph's three
    terms collapse to one: ``K hpᵀ + hp Kᵀ − s K Kᵀ = β hp hpᵀ`` with ``β = c (2 − s c)``. β is
    Joseph's own coefficient, not 1/s: an error δ in c changes it only by ``−s δ²`` (second
    order) and β ≤ 1/s for every c, so P⁺ stays positive semi-definite whatever the gain's
    rounding. Written as ``P − g gᵀ`` with ``g = √β · hp`` it is symmetric bit for bit
    (``g_i g_j = g_j g_i``). With frozen rows the gain is not a multiple of hp and the general
    ``P − (B + Bᵀ)``, ``B = K (hp − ½ s K)ᵀ`` of the module docstring is used.
    """
    c = 1.0 / s
    if frozen_rows is None:
        g = hp * math.sqrt(c * (2.0 - s * c))
        return x + hp * (c * innovation), P - np.dot(g[:, None], g[None, :])
    K = hp * c
    K[frozen_rows] = 0.0
    B = np.dot(K[:, None], (hp - K * (0.5 * s))[None, :])
    return x + K * innovation, P - (B + B.T)
