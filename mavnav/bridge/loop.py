"""The one event loop: timers and readable file descriptors, on an injected clock.

Real time: the loop waits in ``selectors.select`` until the next timer or a readable fd.
Simulation: :class:`SteppedWaiter` jumps the stepped clock to the next timer (``speedup`` 0:
as fast as the CPU allows; otherwise paced to ``speedup`` × real time) and polls the fds without
waiting, so SITL and replay run the same callbacks deterministically. Timers that fire at the
same instant run in the order of their ``priority`` (lower first), and so do the callbacks of
fds readable at the same wake-up (the IMU's data-ready line before a flooded link).
"""

from __future__ import annotations

import heapq
import itertools
import selectors
from collections.abc import Callable

from mavnav.drivers.clock import MonotonicClock, SteppedClock


class RealWaiter:
    def __init__(self, clock: MonotonicClock) -> None:
        self.clock = clock
        self.selector = selectors.DefaultSelector()

    def wait_until(self, t_us: int) -> list:
        timeout = max(0.0, (t_us - self.clock.now_us()) / 1e6)
        return [key.data for key, _ in self.selector.select(timeout)] if self.selector.get_map() else self._sleep(t_us)

    def _sleep(self, t_us: int) -> list:
        self.clock.sleep_until_us(t_us)
        return []


class SteppedWaiter:
    """Advance a :class:`SteppedClock`; optionally pace against a real clock (``speedup`` > 0)."""

    def __init__(self, clock: SteppedClock, speedup: float = 0.0, real: MonotonicClock | None = None) -> None:
        self.clock = clock
        self.selector = selectors.DefaultSelector()
        self._speedup = speedup
        self._real = real or MonotonicClock()
        self._start = (clock.now_us(), self._real.now_us())

    def wait_until(self, t_us: int) -> list:
        if self._speedup > 0:
            sim0, real0 = self._start
            self._real.sleep_until_us(real0 + round((t_us - sim0) / self._speedup))
        self.clock.sleep_until_us(t_us)
        return [key.data for key, _ in self.selector.select(0)] if self.selector.get_map() else []


class EventLoop:
    def __init__(self, clock, waiter) -> None:
        self.clock = clock
        self.waiter = waiter
        self._timers: list = []
        self._seq = itertools.count()
        self.overruns = 0
        self.iterations = 0
        self._stop = False
        self._fd_priority: dict = {}      # callback → priority, for fds readable at once
        self._after_wake: list[Callable[[], None]] = []

    def every(self, period_us: float, callback: Callable[[], None], start_us: int | None = None,
              priority: int = 5) -> None:
        """Call ``callback`` every ``period_us`` (float: no rounding drift at 819.2 Hz)."""
        t = self.clock.now_us() if start_us is None else start_us
        heapq.heappush(self._timers, (t, priority, next(self._seq), float(t), period_us, callback))

    def watch(self, fileobj, callback: Callable[[], None], priority: int = 5) -> None:
        """Call ``callback`` whenever ``fileobj`` (anything with fileno) is readable; of several
        readable at once, the lowest ``priority`` runs first."""
        self.waiter.selector.register(fileobj, selectors.EVENT_READ, callback)
        self._fd_priority[callback] = priority

    def unwatch(self, fileobj) -> None:
        """Stop watching ``fileobj`` (it has closed)."""
        key = self.waiter.selector.unregister(fileobj)
        self._fd_priority.pop(key.data, None)

    def after_wake(self, callback: Callable[[], None]) -> None:
        """Call ``callback`` at the end of every wake-up, after its fd callbacks and timers (to
        send what they queued in one write per link)."""
        self._after_wake.append(callback)

    def stop(self) -> None:
        self._stop = True

    def run(self, until_us: int | None = None) -> None:
        self._stop = False
        while not self._stop and self._timers:
            t_next = self._timers[0][0]
            if until_us is not None and t_next > until_us:
                self.waiter.wait_until(until_us)
                return
            ready = self.waiter.wait_until(t_next)
            if len(ready) > 1:
                ready.sort(key=lambda cb: self._fd_priority.get(cb, 5))
            for callback in ready:
                callback()
            now = self.clock.now_us()
            while self._timers and self._timers[0][0] <= now:
                t, priority, seq, exact, period, callback = heapq.heappop(self._timers)
                if now - t > period:          # a whole period late: count, skip the missed ones
                    self.overruns += 1
                    exact += period * ((now - t) // period)
                callback()
                exact += period
                heapq.heappush(self._timers, (round(exact), priority, seq, exact, period, callback))
            for callback in self._after_wake:
                callback()
            self.iterations += 1
