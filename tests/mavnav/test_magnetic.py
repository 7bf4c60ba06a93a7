import math

import pytest

from mavnav.magnetic import EarthField


def test_wmm_at_sao_carlos():
    field = EarthField().at(-22.0064, -47.8972, 856.0, 2026.9)
    assert math.degrees(field.declination_rad) == pytest.approx(-21.7, abs=0.3)
    n, e, d = field.field_ned_gauss
    assert math.hypot(n, e, d) == pytest.approx(0.228, abs=0.005)
    assert d < 0                                   # the field points up there (southern hemisphere)
    assert math.atan2(e, n) == pytest.approx(field.declination_rad, abs=1e-9)
