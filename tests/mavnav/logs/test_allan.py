import math

import numpy as np
import pytest

from mavnav.logs.allan import allan_deviation, preset_text, slope


def test_white_noise_density_is_recovered_within_5_percent():
    rate, density = 100.0, 7.6e-4                        # rad/s/√Hz, the thesis's gyro x
    rng = np.random.default_rng(1)
    samples = rng.standard_normal(200_000) * density * math.sqrt(rate)
    r = allan_deviation(samples, rate)
    assert r.density == pytest.approx(density, rel=0.05)
    assert slope(r, 0.05, 50.0) == pytest.approx(-0.5, abs=0.05)


def test_random_walk_has_slope_plus_one_half():
    rate = 100.0
    rng = np.random.default_rng(2)
    walk = np.cumsum(rng.standard_normal(200_000)) * 1e-4
    r = allan_deviation(walk, rate)
    assert slope(r, 1.0, 200.0) == pytest.approx(0.5, abs=0.08)


def test_preset_text_is_a_loadable_converted_preset(tmp_path):
    from mavnav.config import load_preset
    rng = np.random.default_rng(3)
    n = 400_000                                            # ~8 min at 819.2 Hz: τ = 1 s well averaged
    accel = [allan_deviation(rng.standard_normal(n) * 0.1, 819.2) for _ in range(3)]
    gyro = [allan_deviation(rng.standard_normal(n) * 0.02, 819.2) for _ in range(3)]
    path = tmp_path / "measured.toml"
    path.write_text(preset_text(accel, gyro, "test"))
    params = load_preset(path, 819.2)
    assert params.accel_sigma_m_s2[0] == pytest.approx(0.1, rel=0.05)     # density × √rate = per-sample σ
    assert params.gyro_sigma_rad_s[2] == pytest.approx(0.02, rel=0.05)
