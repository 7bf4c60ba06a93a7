"""The injected monotonic clock: the only place in mavnav that reads time.

Every sample, timer and MAVLink timestamp takes its time from a :class:`Clock` handed to it,
never from the wall clock. The real clock wraps ``time.monotonic_ns``; the stepped clock is
advanced by its owner (SITL, replay, tests), so those run faster than real time and
bit-identically for the same inputs.

Times are integer microseconds (``*_us``) since an arbitrary epoch (boot, or simulation start).
"""

from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    """Anything that tells monotonic time in integer microseconds."""

    def now_us(self) -> int: ...


class MonotonicClock:
    """The real clock: ``time.monotonic_ns`` in µs (CLOCK_MONOTONIC on Linux, never steps)."""

    def now_us(self) -> int:
        return time.monotonic_ns() // 1000

    def now_ns(self) -> int:
        """The same clock in ns (a free-running fake compares it with a kernel timer's edges)."""
        return time.monotonic_ns()

    def sleep_until_us(self, t_us: int) -> None:
        """Sleep until the clock reads ``t_us`` (returns at once if it is already past)."""
        delay_s = (t_us - self.now_us()) / 1e6
        if delay_s > 0:
            time.sleep(delay_s)


class SteppedClock:
    """A simulated clock that moves only when its owner says so.

    Parameters
    ----------
    start_us : int
        Initial reading, µs.
    """

    def __init__(self, start_us: int = 0) -> None:
        self._t_us = int(start_us)

    def now_us(self) -> int:
        return self._t_us

    def advance_us(self, dt_us: int) -> int:
        """Move forward by ``dt_us`` ≥ 0 µs and return the new reading."""
        if dt_us < 0:
            raise ValueError(f"a monotonic clock cannot go back ({dt_us} µs)")
        self._t_us += int(dt_us)
        return self._t_us

    def set_us(self, t_us: int) -> None:
        """Jump forward to ``t_us`` (never backward)."""
        self.advance_us(int(t_us) - self._t_us)

    def sleep_until_us(self, t_us: int) -> None:
        """In simulation, sleeping is advancing the clock."""
        if t_us > self._t_us:
            self._t_us = int(t_us)


def thread_cpu_ns() -> int:
    """CPU time used by the calling thread, ns (for benchmarks: booking a fake device's share)."""
    return time.thread_time_ns()


def thread_cpu_us() -> int:
    """CPU time used by the calling thread, µs (for benchmarks: the bridge's share of a core)."""
    return time.thread_time_ns() // 1000


def wall_time_us() -> int:
    """UTC wall-clock time in µs. Only for MAVLink signing timestamps, which the protocol defines
    from 2015-01-01 UTC; everything else uses a monotonic :class:`Clock`."""
    return time.time_ns() // 1000
