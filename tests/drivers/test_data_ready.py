"""The ADIS16407's DIO1 data-ready line through the gpiod wrapper, with the fake at the gpiod boundary."""

import selectors

import pytest

from mavnav.drivers import adis16407 as chip
from mavnav.drivers.adis16407 import Adis16407, ImuError
from mavnav.drivers.buses import BusProtocolError
from mavnav.drivers.clock import SteppedClock
from mavnav.drivers.linux import DeviceError, GpioDataReady, parse_gpio
from mavnav.sitl.devices.adis16407 import FakeAdis16407
from mavnav.sitl.devices.gpio import FakeLineRequest

G = 9.80665


def started():
    clock = SteppedClock(1_000_000)
    fake = FakeAdis16407(clock, powered_at_us=0)
    fake.data_ready = FakeLineRequest(clock, 17)
    line = GpioDataReady(fake.data_ready)
    imu = Adis16407(fake, clock, data_ready=line)
    imu.start()
    return clock, fake, line, imu


def readable(line) -> bool:
    with selectors.DefaultSelector() as sel:
        sel.register(line, selectors.EVENT_READ)
        return bool(sel.select(0))


def test_each_latched_sample_raises_the_line_once_and_reading_it_clears_it():
    clock, fake, line, imu = started()
    assert fake._regs[chip.MSC_CTRL] & 0x7 == chip.MSC_CTRL_DATA_READY and not readable(line)
    for _ in range(3):
        clock.advance_us(1221)
        fake.latch((0.0, 0.0, 0.0), (0.0, 0.0, -G), (0.2, 0.0, 0.4), 90_000.0)
        assert readable(line)
        assert line.drain() == 1 and not readable(line)
        assert imu.read() is not None
    assert fake.unread == 0 and fake.latched == 3


def test_a_late_reader_sees_every_edge_and_the_fake_counts_the_lost_sample():
    clock, fake, line, imu = started()
    for _ in range(2):
        clock.advance_us(1221)
        fake.latch((0.0, 0.0, 0.0), (0.0, 0.0, -G), (0.2, 0.0, 0.4), 90_000.0)
    assert line.drain() == 2 and fake.unread == 1          # one sample overwritten unread


def test_the_fake_is_strict_like_the_kernel():
    _, fake, line, _ = started()
    with pytest.raises(BusProtocolError, match="would block"):
        line.drain()
    line.close()
    with pytest.raises(BusProtocolError, match="released"):
        fake.data_ready.read_edge_events()


def test_the_line_stays_low_when_data_ready_is_disabled():
    clock, fake, line, imu = started()
    imu.write_register(chip.MSC_CTRL, 0x0000)
    fake.latch((0.0, 0.0, 0.0), (0.0, 0.0, -G), (0.2, 0.0, 0.4), 90_000.0)
    assert not readable(line)


def test_a_chip_that_does_not_keep_msc_ctrl_fails_start():
    class Stuck(FakeAdis16407):
        def _write(self, address, byte):
            if address in (chip.MSC_CTRL, chip.MSC_CTRL + 1):
                return
            super()._write(address, byte)

    clock = SteppedClock(1_000_000)
    fake = Stuck(clock, powered_at_us=0)
    fake._regs[chip.MSC_CTRL] = 0
    fake._power_on_defaults = lambda: None
    with pytest.raises(ImuError, match="MSC_CTRL"):
        Adis16407(fake, clock, data_ready=GpioDataReady(FakeLineRequest(clock))).start()


def test_gpio_spec_is_checked():
    assert parse_gpio("/dev/gpiochip0:17") == ("/dev/gpiochip0", 17)
    with pytest.raises(DeviceError, match="expected /dev/gpiochipN:LINE"):
        parse_gpio("/dev/gpiochip0")
