"""Chi-square innovation gate thresholds, exact for 1, 2 and 3 degrees of freedom.

A gate of ``g`` standard deviations means: accept with the probability that a 1-D Gaussian
lies within ±g σ, for any measurement dimension m. The threshold on the normalised innovation
squared ``yᵀ S⁻¹ y`` is the chi-square(m) quantile at that probability (for m = 1 it is g²).
"""

from __future__ import annotations

import math
from functools import lru_cache


def _chi2_cdf(x: float, dof: int) -> float:
    if dof == 1:
        return math.erf(math.sqrt(x / 2))
    if dof == 2:
        return 1.0 - math.exp(-x / 2)
    if dof == 3:
        return math.erf(math.sqrt(x / 2)) - math.sqrt(2 * x / math.pi) * math.exp(-x / 2)
    raise ValueError(f"gate for {dof} degrees of freedom is not supported")


@lru_cache(maxsize=64)
def chi2_threshold(gate_sigma: float, dof: int) -> float:
    """NIS threshold for a ``gate_sigma``-σ gate on a ``dof``-dimensional measurement."""
    if gate_sigma <= 0:
        return math.inf
    if dof == 1:
        return gate_sigma * gate_sigma
    p = math.erf(gate_sigma / math.sqrt(2))
    lo, hi = 0.0, gate_sigma * gate_sigma * 4 + 20.0
    for _ in range(200):  # bisection to float precision
        mid = 0.5 * (lo + hi)
        if _chi2_cdf(mid, dof) < p:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)
