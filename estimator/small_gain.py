"""Gain terms of 2- and 3-dimensional updates in closed form, in Python floats.

At m ≤ 3 a dozen float operations cost less than one numpy call, so S⁻¹, the normalised
innovation squared and the factor of Joseph's kernel are computed here and handed to the
update (estimator/kalman.py) as one small array.

With every state free the gain is ``K = (H P)ᵀ X`` where ``X ≈ S⁻¹`` is the inverse as computed.
Joseph's form for that gain is ``P⁺ = P − (H P)ᵀ M (H P)`` with ``M = 2X − X S X`` exactly (multiply
out ``K HP + HPᵀ Kᵀ − K S Kᵀ``). M is Joseph's, not X: an error E in X changes it only by
``−E S E`` (second order), and ``M ⪯ S⁻¹`` for every X, so P⁺ stays positive semi-definite whatever
the inverse's rounding. With ``M = L Lᵀ`` (Cholesky) the correction is ``Fᵀ F`` for ``F = Lᵀ H P``,
which numpy evaluates as one symmetric rank-m product: P⁺ is symmetric bit for bit.

Symmetric 2×2 and 3×3 matrices are written out by their upper triangles.
"""

from __future__ import annotations

import math

import numpy as np


def gain_terms(S_rows: list[list[float]], r_diag: list[float], innovation: tuple[float, ...],
               free: bool) -> tuple[np.ndarray, np.ndarray | None, float, tuple[float, ...]] | None:
    """``(G, S_half, yᵀ S⁻¹ y, diag S)`` for ``S = S_rows + diag(r_diag)``, m = 2 or 3.

    Parameters
    ----------
    S_rows : ``H P Hᵀ`` as lists (its upper triangle is read)
    r_diag : the diagonal of R
    innovation : y, with the sign the update uses (see :func:`mavnav.estimator.kalman.selection_of`)
    free : every state may change (no frozen gain rows)

    Returns
    -------
    ``free``: ``G = [Lᵀ; (X y)ᵀ]`` with ``L Lᵀ = 2X − X S X`` and ``S_half`` None; otherwise, or
    when that Cholesky fails to rounding (S nearly singular), ``G = [X; (X y)ᵀ]`` and
    ``S_half = ½ S`` for the general form. None unless S is positive definite (the filter diverged).
    """
    if len(S_rows) == 3:
        return _terms3(S_rows, r_diag, innovation, free)
    if len(S_rows) == 2:
        return _terms2(S_rows, r_diag, innovation, free)
    raise ValueError(f"closed-form gain for 2 or 3 measurements, not {len(S_rows)}")


def _terms2(S_rows, r_diag, y, free):
    (a, b), (_, d) = S_rows
    a, d = a + r_diag[0], d + r_diag[1]
    det = a * d - b * b
    if not (a > 0.0 and 0.0 < det < math.inf):
        return None
    k = 1.0 / det
    x00, x01, x11 = d * k, -b * k, a * k
    y0, y1 = y
    u0, u1 = x00 * y0 + x01 * y1, x01 * y0 + x11 * y1
    nis = y0 * u0 + y1 * u1
    if free:
        factor = _joseph_factor2(a, b, d, x00, x01, x11)
        if factor is not None:
            return np.array([*factor, u0, u1]).reshape(3, 2), None, nis, (a, d)
        # M's Cholesky failed to rounding (S nearly singular): the general form needs no factor
    both = np.array([x00, x01, x01, x11, u0, u1, a, b, b, d]).reshape(5, 2)
    return both[:3], both[3:] * 0.5, nis, (a, d)


def _joseph_factor2(a, b, d, x00, x01, x11) -> list[float] | None:
    """Lᵀ (row-major) with ``L Lᵀ = M = 2X − X S X``, or None if M is not numerically PD."""
    t00, t01 = a * x00 + b * x01, a * x01 + b * x11          # T = S X
    t10, t11 = b * x00 + d * x01, b * x01 + d * x11
    m00 = 2.0 * x00 - (x00 * t00 + x01 * t10)               # M = 2X − X T
    m01 = 2.0 * x01 - (x00 * t01 + x01 * t11)
    m11 = 2.0 * x11 - (x01 * t01 + x11 * t11)
    if not m00 > 0.0:
        return None
    l00 = math.sqrt(m00)
    l10 = m01 / l00
    p11 = m11 - l10 * l10
    if not p11 > 0.0:
        return None
    return [l00, l10, 0.0, math.sqrt(p11)]


def _terms3(S_rows, r_diag, y, free):
    (a, b, c), (_, d, e), (_, _, f) = S_rows
    a, d, f = a + r_diag[0], d + r_diag[1], f + r_diag[2]
    c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
    det = a * c00 + b * c01 + c * c02
    if not (a > 0.0 and a * d - b * b > 0.0 and 0.0 < det < math.inf):   # Sylvester's criterion
        return None
    k = 1.0 / det
    x00, x01, x02 = c00 * k, c01 * k, c02 * k
    x11, x12, x22 = (a * f - c * c) * k, (b * c - a * e) * k, (a * d - b * b) * k
    y0, y1, y2 = y
    u0 = x00 * y0 + x01 * y1 + x02 * y2
    u1 = x01 * y0 + x11 * y1 + x12 * y2
    u2 = x02 * y0 + x12 * y1 + x22 * y2
    nis = y0 * u0 + y1 * u1 + y2 * u2
    if free:
        factor = _joseph_factor3(a, b, c, d, e, f, x00, x01, x02, x11, x12, x22)
        if factor is not None:
            return np.array([*factor, u0, u1, u2]).reshape(4, 3), None, nis, (a, d, f)
        # M's Cholesky failed to rounding (S nearly singular): the general form needs no factor
    both = np.array([x00, x01, x02, x01, x11, x12, x02, x12, x22, u0, u1, u2, a, b, c, b, d, e, c, e, f])
    both = both.reshape(7, 3)
    return both[:4], both[4:] * 0.5, nis, (a, d, f)


def _joseph_factor3(a, b, c, d, e, f, x00, x01, x02, x11, x12, x22) -> list[float] | None:
    """Lᵀ (row-major) with ``L Lᵀ = M = 2X − X S X``, or None if M is not numerically PD."""
    t00, t01, t02 = a * x00 + b * x01 + c * x02, a * x01 + b * x11 + c * x12, a * x02 + b * x12 + c * x22
    t10, t11, t12 = b * x00 + d * x01 + e * x02, b * x01 + d * x11 + e * x12, b * x02 + d * x12 + e * x22
    t20, t21, t22 = c * x00 + e * x01 + f * x02, c * x01 + e * x11 + f * x12, c * x02 + e * x12 + f * x22
    m00 = 2.0 * x00 - (x00 * t00 + x01 * t10 + x02 * t20)
    m01 = 2.0 * x01 - (x00 * t01 + x01 * t11 + x02 * t21)
    m02 = 2.0 * x02 - (x00 * t02 + x01 * t12 + x02 * t22)
    m11 = 2.0 * x11 - (x01 * t01 + x11 * t11 + x12 * t21)
    m12 = 2.0 * x12 - (x01 * t02 + x11 * t12 + x12 * t22)
    m22 = 2.0 * x22 - (x02 * t02 + x12 * t12 + x22 * t22)
    if not m00 > 0.0:
        return None
    l00 = math.sqrt(m00)
    l10, l20 = m01 / l00, m02 / l00
    p11 = m11 - l10 * l10
    if not p11 > 0.0:
        return None
    l11 = math.sqrt(p11)
    l21 = (m12 - l20 * l10) / l11
    p22 = m22 - l20 * l20 - l21 * l21
    if not p22 > 0.0:
        return None
    return [l00, l10, l20, 0.0, l11, l21, 0.0, 0.0, math.sqrt(p22)]
