import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavnav.drivers import adis16407 as chip
from mavnav.drivers.adis16407 import Adis16407, ImuError, decode, register_value, write_frames
from mavnav.drivers.buses import BusProtocolError
from mavnav.drivers.clock import SteppedClock
from mavnav.sitl.devices.adis16407 import FakeAdis16407

G = 9.80665


def started(clock=None, gyro_range=300):
    clock = clock or SteppedClock(1_000_000)
    fake = FakeAdis16407(clock, powered_at_us=0)
    imu = Adis16407(fake, clock, gyro_range)
    imu.start()
    return clock, fake, imu


def test_decode_known_words_including_negative_and_full_scale():
    regs = chip.output_registers(300)
    assert register_value(regs[0], 0x8000 | 0x0014) == pytest.approx(math.radians(20 * 0.05))
    assert register_value(regs[0], 0x3FFF) == pytest.approx(math.radians(-0.05))          # −1 LSB
    assert register_value(regs[0], 0x1FFF) == pytest.approx(math.radians(8191 * 0.05))    # + full scale
    assert register_value(regs[0], 0xE000) == pytest.approx(math.radians(-8192 * 0.05))   # − full scale, flags set
    assert register_value(regs[5], 0x8000 | 0x3ED4) == pytest.approx(-300 * 3.333e-3 * G)               # ≈ −1 g
    assert register_value(regs[6], 0x0190) == pytest.approx(0.2)                           # 400 × 0.5 mgauss
    assert register_value(regs[11], 0x0FF9) == pytest.approx(25.0 - 7 * 0.136)              # 12-bit temp
    assert register_value(regs[12], 0x8000 | 2068) == pytest.approx(2068 * 2.418e-3)        # supply, unsigned
    words = [0x8000] * 9 + [12665, 0x8000, 0x8000, 0x8000 | 2068]
    sample = decode(words, 42, 300)
    assert sample.t_us == 42 and sample.pressure_pa == pytest.approx(12665 * 8.0 + 128 * 100 * 0.0003125)
    assert not sample.alarm
    assert decode([0x4000] + words[1:], 0, 300, diag_stat=0x0010).diag_stat == 0x0010


def test_gyro_range_scales():
    assert register_value(chip.output_registers(75)[0], 100) == pytest.approx(math.radians(1.25))
    assert register_value(chip.output_registers(150)[0], 100) == pytest.approx(math.radians(2.5))


def test_write_frames_and_thesis_erratum():
    assert write_frames(chip.SMPL_PRD, 0x0001) == (0xBA01, 0xBB00)   # the thesis's 0xBB00 wrote only the upper byte
    assert write_frames(chip.SENS_AVG, 0x0400) == (0xBC00, 0xBD04)


def test_start_checks_id_resets_and_configures():
    clock, fake, imu = started(gyro_range=150)
    assert fake.sample_period_us == pytest.approx(1220.7, abs=0.1)      # 819.2 Hz
    assert fake.averaging_taps == 1 and fake.gyro_range_dps == 150
    assert clock.now_us() >= 1_000_000 + chip.RESET_WAIT_US


def test_wrong_product_id_fails_clearly():
    clock = SteppedClock(1_000_000)

    class Other(FakeAdis16407):
        def _power_on_defaults(self):
            super()._power_on_defaults()
            self._regs[chip.PROD_ID] = 0x4015

    with pytest.raises(ImuError, match=r"PROD_ID reads 0x4015, expected 0x4017"):
        Adis16407(Other(clock, powered_at_us=0), clock).start()
    dead = FakeAdis16407(clock, powered_at_us=0)
    dead.disconnected = True   # MISO high: every word 0xFFFF
    with pytest.raises(ImuError, match="no response"):
        Adis16407(dead, clock).start()


def test_reads_decode_what_the_chip_latched():
    clock, fake, imu = started()
    fake.latch((0.1, -0.2, 0.3), (0.5, -0.4, -G), (0.2, -0.05, 0.1), 91_500.0, 31.0, 5.02)
    s = imu.read()
    assert s.gyro_rad_s == pytest.approx((0.1, -0.2, 0.3), abs=math.radians(0.05) / 2)
    assert s.accel_m_s2 == pytest.approx((0.5, -0.4, -G), abs=0.0334 / 2)
    assert s.mag_gauss == pytest.approx((0.2, -0.05, 0.1), abs=0.00025)
    assert s.pressure_pa == pytest.approx(91_500.0, abs=0.04) and s.temperature_c == pytest.approx(31.0, abs=0.07)
    assert s.supply_v == pytest.approx(5.02, abs=0.0013)


def test_repeated_samples_are_dropped_and_lost_ones_counted():
    clock, fake, imu = started()
    period = 1_000_000 / 819.2
    t0 = clock.now_us()
    delivered = 0
    for k in range(1, 41):
        clock.set_us(t0 + round(k * period))
        fake.latch((0, 0, 0), (0, 0, -G), (0.2, 0, 0), 90_000.0)
        if k % 10 == 5:                 # latched but never read: overwritten, one lost each time
            continue
        delivered += imu.read() is not None
        assert imu.read() is None        # an immediate second read repeats: ND clear
    assert imu.stats.delivered == delivered == 36
    assert imu.stats.repeated == 36
    assert imu.stats.lost == 4
    assert imu.stats.interval_max_us >= 2 * period - 1
    assert imu.stats.jitter_us > 0


def test_alarm_flag_reads_diag_stat():
    clock, fake, imu = started()
    fake.alarm_bits = 0x0020
    fake.latch((0, 0, 0), (0, 0, -G), (0.2, 0, 0), 90_000.0)
    s = imu.read()
    assert s.alarm and s.diag_stat == 0x0020 and imu.stats.alarms == 1


def test_the_fake_is_strict():
    clock = SteppedClock(0)
    fake = FakeAdis16407(clock, powered_at_us=0)
    with pytest.raises(BusProtocolError, match="start-up"):
        fake.transfer16(0x5600)
    clock.set_us(300_000)
    with pytest.raises(BusProtocolError, match="unknown register"):
        fake.transfer16(0x0300)
    with pytest.raises(BusProtocolError, match="read-only"):
        fake.transfer16(0x8456)
    fake.mode = 0
    with pytest.raises(BusProtocolError, match="mode 0"):
        fake.transfer16(0x5600)
    fake.mode, fake.max_speed_hz = 3, 2_000_000
    with pytest.raises(BusProtocolError, match="1 MHz"):
        fake.transfer16(0x5600)
    fake.max_speed_hz = 1_000_000
    fake.transfer16(0xC280)                      # soft reset
    with pytest.raises(BusProtocolError, match="reset"):
        fake.transfer16(0x5600)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(0, 0xFFFF), min_size=13, max_size=13), st.sampled_from([75, 150, 300]))
def test_decode_table_is_register_value_word_by_word(words, gyro_range):
    regs = chip.output_registers(gyro_range)
    s = decode(words, 0, gyro_range)
    v = [register_value(r, w) for r, w in zip(regs, words, strict=True)]
    assert (*s.gyro_rad_s, *s.accel_m_s2, *s.mag_gauss) == tuple(v[0:9])
    assert (s.pressure_pa, s.temperature_c, s.supply_v) == (v[9] + v[10], v[11], v[12])
    assert s.alarm == any(w & chip.EA_BIT for r, w in zip(regs, words, strict=True) if r.flags)
