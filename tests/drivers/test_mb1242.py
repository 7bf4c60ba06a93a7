import errno
import math

import pytest

from mavnav.drivers.buses import BusProtocolError
from mavnav.drivers.clock import SteppedClock
from mavnav.drivers.mb1242 import Mb1242, check_new_address
from mavnav.sitl.devices.mb1242 import FakeMb1242


def make(**kwargs):
    clock = SteppedClock(0)
    fake = FakeMb1242(clock)
    return clock, fake, Mb1242(fake, clock, **kwargs)


def cycle(clock, sonar, step_us=5_000, limit_us=1_000_000):
    """Poll until a sample comes out; never blocks inside the driver."""
    for _ in range(limit_us // step_us):
        sample = sonar.poll()
        if sample is not None:
            return sample
        clock.advance_us(step_us)
    raise AssertionError("no sample")


def test_trigger_wait_read_big_endian_cm():
    clock, fake, sonar = make(ranging_time_ms=80)
    fake.set_range(0.70)
    t0 = clock.now_us()
    s = cycle(clock, sonar)
    assert s.valid and s.raw_cm == 70 and s.range_m == pytest.approx(0.70) and s.t_us == t0
    assert clock.now_us() - t0 >= 80_000
    fake.set_range(3.21)
    assert cycle(clock, sonar).raw_cm == 321


def test_poll_never_blocks_and_reports_when_it_is_due():
    clock, fake, sonar = make(ranging_time_ms=100)
    assert sonar.poll() is None and sonar.ranging
    assert sonar.next_due_us() == 100_000
    clock.advance_us(99_999)
    assert sonar.poll() is None
    clock.advance_us(1)
    assert sonar.poll() is not None and not sonar.ranging


def test_nack_while_ranging_is_what_the_fake_does():
    clock, fake, sonar = make()
    fake.write(0x70, bytes([0x51]))
    with pytest.raises(OSError) as err:
        fake.read(0x70, 2)
    assert err.value.errno == errno.EREMOTEIO


def test_out_of_range_readings_are_invalid():
    clock, fake, sonar = make(min_range_m=0.2, max_range_m=7.0)
    fake.set_range(7.5)
    s = cycle(clock, sonar)
    assert not s.valid and s.raw_cm == 750 and s.error == "out of range"
    fake.force_raw_cm = 0
    s = cycle(clock, sonar)
    assert not s.valid and sonar.stats.out_of_range == 2


@pytest.mark.parametrize("code", [errno.ENXIO, errno.EREMOTEIO, errno.EIO])
def test_i2c_error_mid_cycle_marks_invalid_counts_and_restarts(code):
    clock, fake, sonar = make()
    fake._nack_errno = code
    fake.set_range(1.5)
    sonar.poll()                        # command sent
    fake.fail_next = 1
    clock.advance_us(100_000)
    s = sonar.poll()                    # the read fails
    assert s is not None and not s.valid and math.isnan(s.range_m) and s.error == f"i2c: errno {code}"
    assert sonar.stats.i2c_errors == 1 and not sonar.ranging
    s = cycle(clock, sonar)             # the next cycle works
    assert s.valid and s.raw_cm == 150
    fake.fail_next = 1                  # an error on the command itself
    s = sonar.poll()
    assert s is not None and not s.valid and sonar.stats.i2c_errors == 2


def test_fake_is_strict():
    clock, fake, _ = make()
    with pytest.raises(BusProtocolError, match="before any range command"):
        fake.read(0x70, 2)
    with pytest.raises(BusProtocolError, match="unknown command"):
        fake.write(0x70, bytes([0x52]))
    with pytest.raises(OSError):
        fake.write(0x71, bytes([0x51]))   # nobody at that address


def test_address_change():
    clock, fake, sonar = make()
    for bad in (0, 80, 164, 170, 225, 300, -2):
        with pytest.raises(ValueError):
            check_new_address(bad)
    sonar.change_address(0xE2)
    assert fake.address == 0x71 and sonar.address == 0x71
    fake.set_range(2.0)
    assert cycle(clock, sonar).raw_cm == 200
