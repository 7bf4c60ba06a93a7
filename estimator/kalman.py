"""The measurement update as pure functions, in Joseph form for any gain.

Joseph form ``P⁺ = (I − K H) P⁻ (I − K H)ᵀ + K R Kᵀ`` multiplied out is
``P⁺ = P⁻ − K (H P⁻) − (H P⁻)ᵀ Kᵀ + K S Kᵀ`` with ``S = H P⁻ Hᵀ + R`` — the same expression for
*any* K, which matters because the thesis's option of leaving the quaternion out of
position/velocity updates (§4.4.1) zeroes rows of the optimal gain. With ``B = K (H P⁻ − ½ S Kᵀ)``
the three correction terms are exactly ``B + Bᵀ``, so

    P⁺ = P⁻ − (B + Bᵀ)

costs one n×n product and is symmetric bit for bit (``B_ij + B_ji`` and ``B_ji + B_ij`` are the same
IEEE sum) whenever P⁻ is: the symmetrisation is built in, no separate ``½(P + Pᵀ)`` pass is needed.
benchmarks/estimator_speed.py compares it with the textbook evaluation.
"""

from __future__ import annotations

import math

import numpy as np


def innovation_covariance(P: np.ndarray, H: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(H P, S = H P Hᵀ + R)`` for a dense H."""
    HP = H @ P
    return HP, HP @ H.T + R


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


def gain_inputs(S_rows: list[list[float]], r_diag: list[float],
                innovation: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray, float, tuple[float, ...]] | None:
    """``(G, ½ S, yᵀ S⁻¹ y, diag S)`` for ``S = S_rows + diag(r_diag)``, m = 2 or 3, closed form.

    ``G = [S⁻¹; (S⁻¹ y)ᵀ]`` is (m + 1)×m, so that one product ``G (H P)`` gives both the transposed
    gain ``Kᵀ = S⁻¹ H P`` and the state correction ``K y = (H P)ᵀ S⁻¹ y`` (:func:`joseph_update`).
    ``S_rows`` is ``H P Hᵀ`` as lists; its upper triangle is read, so S comes out exactly symmetric.
    Returns None unless S is positive definite (a diverged filter). Python floats and one array at
    the end: at m ≤ 3 that is several times faster than numpy's inverse and products.
    """
    if len(S_rows) == 2:
        (a, b), (_, d) = S_rows
        a, d = a + r_diag[0], d + r_diag[1]
        det = a * d - b * b
        if not (a > 0.0 and 0.0 < det < math.inf):
            return None
        k = 1.0 / det
        i00, i01, i11 = d * k, -b * k, a * k
        y0, y1 = innovation
        u0, u1 = i00 * y0 + i01 * y1, i01 * y0 + i11 * y1
        both = np.array([i00, i01, i01, i11, u0, u1, 0.5 * a, 0.5 * b, 0.5 * b, 0.5 * d]).reshape(5, 2)
        return both[:3], both[3:], y0 * u0 + y1 * u1, (a, d)
    if len(S_rows) != 3:
        raise ValueError(f"closed-form gain for 2 or 3 measurements, not {len(S_rows)}")
    (a, b, c), (_, d, e), (_, _, f) = S_rows
    a, d, f = a + r_diag[0], d + r_diag[1], f + r_diag[2]
    c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
    det = a * c00 + b * c01 + c * c02
    if not (a > 0.0 and a * d - b * b > 0.0 and 0.0 < det < math.inf):   # Sylvester's criterion
        return None
    k = 1.0 / det
    c00, c01, c02 = c00 * k, c01 * k, c02 * k
    c11, c12, c22 = (a * f - c * c) * k, (b * c - a * e) * k, (a * d - b * b) * k
    y0, y1, y2 = innovation
    u0, u1, u2 = c00 * y0 + c01 * y1 + c02 * y2, c01 * y0 + c11 * y1 + c12 * y2, c02 * y0 + c12 * y1 + c22 * y2
    a2, b2, c2, d2, e2, f2 = 0.5 * a, 0.5 * b, 0.5 * c, 0.5 * d, 0.5 * e, 0.5 * f
    both = np.array([c00, c01, c02, c01, c11, c12, c02, c12, c22, u0, u1, u2,
                     a2, b2, c2, b2, d2, e2, c2, e2, f2]).reshape(7, 3)
    return both[:4], both[4:], y0 * u0 + y1 * u1 + y2 * u2, (a, d, f)


def joseph_update(x: np.ndarray, P: np.ndarray, HP: np.ndarray, G: np.ndarray, S_half: np.ndarray,
                  frozen_rows: slice | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Vector update; returns fresh ``(x⁺, P⁺)``, P⁺ exactly symmetric if P is.

    Parameters
    ----------
    x : (n,) state; P : (n, n) covariance
    HP : (m, n) ``H P``
    G, S_half : ``[S⁻¹; (S⁻¹ y)ᵀ]`` and ``½ S``, from :func:`gain_inputs` (y = z − h(x⁻))
    frozen_rows : states the update must not change (their gain rows are zeroed)
    """
    dot = np.dot                           # np.dot: ~0.2 µs less per call than @ at these sizes
    KD = dot(G, HP)                        # [Kᵀ; (K y)ᵀ]: K = (H P)ᵀ S⁻¹ with S symmetric
    if frozen_rows is not None:
        KD[:, frozen_rows] = 0.0
    m = len(S_half)
    Kt = KD[:m]
    B = dot(Kt.T, HP - dot(S_half, Kt))    # K (H P − ½ S Kᵀ)
    return x + KD[m], P - (B + B.T)


def joseph_update_scalar(x: np.ndarray, P: np.ndarray, innovation: float, hp: np.ndarray, s: float,
                         frozen_rows: slice | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Scalar update with ``hp = H P`` as an (n,) vector and ``s = H P Hᵀ + R`` as a float.

    ``B = K (hp − ½ s K)ᵀ`` as one outer product; P⁺ = P − (B + Bᵀ) as in the module docstring.
    """
    K = hp * (1.0 / s)
    if frozen_rows is not None:
        K[frozen_rows] = 0.0
    B = np.dot(K[:, None], (hp - K * (0.5 * s))[None, :])
    return x + K * innovation, P - (B + B.T)
