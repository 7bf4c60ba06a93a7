"""ADIS16407 measurement range and mounting: saturation flagged, the board's rotation undone."""

import math

import numpy as np
import pytest

from mavnav.drivers import adis16407 as chip
from mavnav.drivers.adis16407 import Adis16407, is_saturated
from mavnav.drivers.clock import SteppedClock
from mavnav.drivers.orientation import ROTATION_NAMES, rotate, rotation_matrix, transpose
from mavnav.sitl.devices.adis16407 import FakeAdis16407

G = 9.80665
LEVEL = ((0.0, 0.0, 0.0), (0.0, 0.0, -G), (0.2, 0.0, 0.4), 90_000.0)


def started(gyro_range=300, mounting="NONE", rotation="NONE"):
    clock = SteppedClock(1_000_000)
    fake = FakeAdis16407(clock, powered_at_us=0, mounting=mounting)
    imu = Adis16407(fake, clock, gyro_range, rotation=rotation)
    imu.start()
    return clock, fake, imu


@pytest.mark.parametrize("gyro_range, limit_dps", [(300, 350.0), (150, 175.0), (75, 87.5)])
def test_a_gyro_at_full_scale_is_saturated_and_counted(gyro_range, limit_dps):
    clock, fake, imu = started(gyro_range)
    fake.latch((math.radians(limit_dps - 5), 0.0, 0.0), *LEVEL[1:])
    inside = imu.read()
    assert not inside.saturated
    clock.advance_us(1221)
    fake.latch((0.0, math.radians(-3 * limit_dps), 0.0), *LEVEL[1:])      # a spin far beyond the range
    clipped = imu.read()
    assert clipped.saturated and imu.stats.saturated == 1
    assert clipped.gyro_rad_s[1] == pytest.approx(-math.radians(limit_dps), abs=chip.GYRO_SCALE_RAD_S[gyro_range])


def test_an_accelerometer_at_18_g_is_saturated():
    clock, fake, imu = started()
    fake.latch(LEVEL[0], (0.0, 0.0, -17.5 * G), *LEVEL[2:])
    assert not imu.read().saturated
    clock.advance_us(1221)
    fake.latch(LEVEL[0], (25 * G, 0.0, -G), *LEVEL[2:])                     # a crash: the element clips
    s = imu.read()
    assert s.saturated and s.accel_m_s2[0] == pytest.approx(18 * G, abs=chip.ACCEL_M_S2_PER_LSB)


def test_saturation_is_judged_per_axis_with_one_lsb_of_margin():
    full = chip.GYRO_FULL_SCALE_RAD_S[300]
    assert is_saturated((0.0, -full, 0.0), (0.0, 0.0, -G), 300)
    assert not is_saturated((0.0, -full + 2 * chip.GYRO_SCALE_RAD_S[300], 0.0), (0.0, 0.0, -G), 300)
    assert is_saturated((0.0, 0.0, 0.0), (0.0, 0.0, -chip.ACCEL_FULL_SCALE_M_S2), 300)


def test_rotation_matrices_match_ardupilots_rotate():
    """Spot values of ArduPilot's Vector3::rotate for (x, y, z) = (1, 2, 3)."""
    v = (1.0, 2.0, 3.0)
    expected = {"NONE": (1, 2, 3), "YAW_90": (-2, 1, 3), "YAW_180": (-1, -2, 3), "YAW_270": (2, -1, 3),
                "ROLL_180": (1, -2, -3), "ROLL_180_YAW_90": (2, 1, -3), "PITCH_180": (-1, 2, -3),
                "ROLL_90": (1, -3, 2), "ROLL_270": (1, 3, -2), "PITCH_90": (3, 2, -1), "PITCH_270": (-3, 2, 1),
                "ROLL_90_YAW_90": (3, 1, 2)}
    for name, want in expected.items():
        assert rotate(rotation_matrix(name), v) == want, name          # exact: right angles are permutations
    s = math.sqrt(0.5)
    assert rotate(rotation_matrix("YAW_45"), (1.0, 0.0, 0.0)) == pytest.approx((s, s, 0.0))


@pytest.mark.parametrize("name", ROTATION_NAMES)
def test_every_rotation_is_proper_orthonormal(name):
    c = np.array(rotation_matrix(name))
    np.testing.assert_allclose(c @ c.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(c) == pytest.approx(1.0)
    np.testing.assert_allclose(np.array(transpose(rotation_matrix(name))), c.T)


def test_unknown_rotation_names_the_choices():
    with pytest.raises(ValueError, match="unknown IMU rotation 'YAW_30'.*ROLL_180"):
        rotation_matrix("YAW_30")


@pytest.mark.parametrize("name", ["ROLL_180", "YAW_90", "ROLL_90_PITCH_180_YAW_90", "YAW_45"])
def test_a_rotated_board_reads_like_an_aligned_one(name):
    body = ((0.1, -0.2, 0.3), (0.5, -0.4, -G), (0.2, -0.05, 0.1), 91_500.0)
    _, aligned_fake, aligned = started()
    _, rotated_fake, rotated = started(mounting=name, rotation=name)
    aligned_fake.latch(*body)
    rotated_fake.latch(*body)
    a, r = aligned.read(), rotated.read()
    lsb = 1.5 if name == "YAW_45" else 0.51        # 45°: the chip quantises mixed axes
    assert r.gyro_rad_s == pytest.approx(a.gyro_rad_s, abs=lsb * chip.GYRO_SCALE_RAD_S[300])
    assert r.accel_m_s2 == pytest.approx(a.accel_m_s2, abs=lsb * chip.ACCEL_M_S2_PER_LSB)
    assert r.mag_gauss == pytest.approx(a.mag_gauss, abs=lsb * chip.MAG_GAUSS_PER_LSB)


def test_a_rotated_board_without_the_rotation_setting_reads_the_chips_axes():
    _, fake, imu = started(mounting="ROLL_180")
    fake.latch(*LEVEL)
    assert imu.read().accel_m_s2[2] == pytest.approx(G, abs=0.02)         # upside down: +1 g on z


def test_the_fakes_inlined_encoder_is_encode():
    from mavnav.sitl.devices.adis16407 import clip, encode

    _, fake, _ = started()
    regs = chip.output_registers(300)
    gyro, accel, mag = (0.1, -7.5, 3.0), (200.0, -0.3, -1e9), (0.2, -0.05, float("nan"))
    fake.latch(gyro, accel, mag, 91_500.0, 31.0, 5.02)
    limits = [chip.GYRO_FULL_SCALE_RAD_S[300]] * 3 + [chip.ACCEL_FULL_SCALE_M_S2] * 3 + [math.inf] * 3
    for reg, value, limit in zip(regs[:9], (*gyro, *accel, *mag), limits, strict=True):
        assert fake._regs[reg.address] == encode(reg, clip(value, limit)) | chip.ND_BIT, reg.name
    assert fake._regs[chip.TEMP_OUT] == encode(regs[11], 31.0) | chip.ND_BIT
    assert fake._regs[chip.SUPPLY_OUT] == encode(regs[12], 5.02) | chip.ND_BIT
