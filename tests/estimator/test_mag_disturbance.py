"""Magnetometer disturbance: the heading is de-weighted, then refused, as the field's magnitude or
dip leaves the field seen at alignment (motor interference)."""

import math

import numpy as np
import pytest

from mavnav.drivers.samples import GpsFix, ImuSample
from mavnav.estimator.ekf import Ekf, EkfOptions
from mavnav.estimator.geodesy import GeoOrigin
from mavnav.estimator.measurements.mag_yaw import disturbance_scale, field_magnitude_and_inclination
from mavnav.pipeline import Pipeline, PipelineOptions

LEVEL = np.array([1.0, 0.0, 0.0, 0.0])


def test_magnitude_and_dip_of_a_level_field():
    g, dip = field_magnitude_and_inclination(np.array([0.2, 0.0, 0.2]), LEVEL)
    assert g == pytest.approx(math.sqrt(0.08)) and dip == pytest.approx(math.radians(45.0))


def test_scale_grows_with_the_misfit_and_refuses_beyond_the_limits():
    ref = (0.5, math.radians(60.0))
    assert disturbance_scale(0.5, math.radians(60.0), *ref) == 1.0
    assert disturbance_scale(0.55, math.radians(60.0), *ref) == pytest.approx(2.0)            # 10 %: σ² × 2
    assert disturbance_scale(0.5, math.radians(63.0), *ref) == pytest.approx(2.0)             # 3°: σ² × 2
    assert disturbance_scale(0.7, math.radians(60.0), *ref) == math.inf                       # 40 %
    assert disturbance_scale(0.5, math.radians(40.0), *ref) == math.inf                       # 20°


@pytest.mark.parametrize("model, refused", [("bias", True), ("thesis", False)])
def test_pipeline_refuses_a_disturbed_field_for_model_bias_only(model, refused):
    statuses = []
    ekf = Ekf(EkfOptions(model=model))
    pipe = Pipeline(ekf, PipelineOptions(origin=GeoOrigin(52.8, -4.12, 20.0), imu_period_s=0.01),
                    on_status=lambda s: statuses.append(s) if s.sensor == "mag" else None)
    for k in range(400):
        t = k * 10_000
        if k % 20 == 0:
            pipe.on_gps(GpsFix(t, t, "", 52.8, -4.12, 20.0, 0.0, 1, 12, 0.6, 0.0, 0.0))
        mag = (0.2, 0.0, 0.4) if k < 200 else (0.2, 0.4, 0.4)       # motors on: +0.4 G on y (|B| +34 %)
        pipe.on_imu(ImuSample(t, (0.0, 0.0, 0.0), (0.0, 0.0, -9.80665), mag, 101325.0, 25.0, 5.0))
    before = [s for s in statuses if s.t_us < 2_000_000]
    after = [s for s in statuses if s.t_us >= 2_000_000]
    assert before and all(s.fused for s in before)
    assert after and all((not s.fused and s.reason == "field disturbed") == refused for s in after)
