"""The filter's recent position and velocity, so that GPS fixes are fused at the time they describe.

A fix arrives ``gps.latency_ms`` after the instant it is valid for (100 ms for the LS20031). Fused
against the present state it compares where the vehicle was with where it is: at 5 m/s that is
0.5 m of false innovation, and the RMC velocity lags the same way under acceleration. The
pipeline therefore shifts each fix forward by what the filter itself integrated since its valid
time, ``z_now = z + (x_now − x_then)`` for position and for velocity, which makes the innovation
``z − x_then``: the measurement against the state at its own time. This is the measurement-shift
form of delayed fusion (ArduPilot's EKFs also compute GPS innovations against a stored state);
the gain uses the present covariance, which over 0.1 s differs only to second order.

"What the filter integrated" must leave out the corrections fused in the meantime: the state
stored at the fix's valid time predates the previous fix's correction, and counting that
correction again would fuse it twice. So the history keeps ``s = x − C``, C being the sum of all
fusion corrections so far, and the shift is ``s_now − s_then``: prediction only.
"""

from __future__ import annotations

from bisect import bisect_left


class StateHistory:
    """``x = [p_n, p_e, p_d, v_n, v_e, v_d]`` after each predict, with the correction sum C of the time.

    Entries keep ``x`` and a reference to the C then in force (a tuple shared until the next
    fusion), so storing one costs three list appends; ``s = x − C`` is formed only when asked.
    """

    def __init__(self, span_us: int) -> None:
        self.span_us = span_us
        self._t: list[int] = []
        self._x: list[list[float]] = []
        self._c: list[tuple[float, ...]] = []
        self._correction: tuple[float, ...] = (0.0,) * 6

    def after_predict(self, t_us: int, pos_vel: list[float]) -> None:
        """Store the predicted state of the IMU sample at ``t_us``."""
        t = self._t
        t.append(t_us)
        self._x.append(pos_vel)
        self._c.append(self._correction)
        if len(t) > 64 and t[0] < t_us - 2 * self.span_us:   # trim in blocks: amortised O(1)
            keep = bisect_left(t, t_us - self.span_us)
            del t[:keep], self._x[:keep], self._c[:keep]

    def after_fusion(self, predicted: list[float], fused: list[float]) -> None:
        """Book what the fusions of one IMU sample changed (``fused − predicted``) as a correction."""
        self._correction = tuple(c + b - a for c, a, b in zip(self._correction, predicted, fused, strict=True))

    def clear(self) -> None:
        """Forget everything (after a filter reset the old states are not the same trajectory)."""
        self._t.clear()
        self._x.clear()
        self._c.clear()

    def _index(self, t_us: int) -> int | None:
        """Index of the stored sample nearest to ``t_us``; None if ``t_us`` is outside what is kept."""
        t = self._t
        if not t or not t[0] <= t_us <= t[-1]:
            return None
        i = bisect_left(t, t_us)
        if i > 0 and t_us - t[i - 1] < t[i] - t_us:
            i -= 1
        return i

    def shift_since(self, t_us: int) -> list[float]:
        """``s_now − s_then``: what prediction alone moved p and v since ``t_us`` (zeros if not covered)."""
        i = self._index(t_us)
        if i is None:
            return [0.0] * 6
        x_now, c_now, x_then, c_then = self._x[-1], self._c[-1], self._x[i], self._c[i]
        return [(a - c) - (b - d) for a, c, b, d in zip(x_now, c_now, x_then, c_then, strict=True)]
