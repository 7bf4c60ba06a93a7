import pytest

from mavnav.drivers.clock import MonotonicClock, SteppedClock


def test_stepped_clock_moves_only_when_told():
    clock = SteppedClock(1000)
    assert clock.now_us() == 1000
    assert clock.advance_us(250) == 1250
    clock.sleep_until_us(2000)
    assert clock.now_us() == 2000
    clock.sleep_until_us(1500)  # the past: no change
    assert clock.now_us() == 2000
    with pytest.raises(ValueError):
        clock.advance_us(-1)
    with pytest.raises(ValueError):
        clock.set_us(10)


def test_monotonic_clock_is_integer_microseconds_and_never_goes_back():
    clock = MonotonicClock()
    readings = [clock.now_us() for _ in range(1000)]
    assert all(isinstance(r, int) for r in readings)
    assert readings == sorted(readings)
