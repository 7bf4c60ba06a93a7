import math

import pytest

from mavnav.estimator.gate import _chi2_cdf, chi2_threshold


def test_thresholds():
    assert chi2_threshold(5.0, 1) == 25.0
    p = math.erf(5.0 / math.sqrt(2))
    assert chi2_threshold(5.0, 2) == pytest.approx(-2 * math.log(1 - p), rel=1e-9)
    assert _chi2_cdf(chi2_threshold(3.0, 3), 3) == pytest.approx(math.erf(3.0 / math.sqrt(2)), abs=1e-12)
    assert chi2_threshold(3.0, 3) == pytest.approx(14.16, abs=0.01)   # chi2.ppf(0.9973, 3)
    assert chi2_threshold(0.0, 2) == math.inf
    with pytest.raises(ValueError):
        chi2_threshold(3.0, 4)
