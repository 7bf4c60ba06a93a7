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
    """``s = x − C`` for ``x = [p_n, p_e, p_d, v_n, v_e, v_d]`` after each predict, for ``span_us``."""

    def __init__(self, span_us: int) -> None:
        self.span_us = span_us
        self._t: list[int] = []
        self._pv: list[list[float]] = []
        self._correction = [0.0] * 6

    def after_predict(self, t_us: int, pos_vel: list[float]) -> None:
        """Store the predicted state of the IMU sample at ``t_us``."""
        self._t.append(t_us)
        self._pv.append([a - c for a, c in zip(pos_vel, self._correction, strict=True)])
        if len(self._t) > 64 and self._t[0] < t_us - 2 * self.span_us:   # trim in blocks: amortised O(1)
            keep = bisect_left(self._t, t_us - self.span_us)
            del self._t[:keep], self._pv[:keep]

    def after_fusion(self, predicted: list[float], fused: list[float]) -> None:
        """Book what the fusions of one IMU sample changed (``fused − predicted``) as a correction."""
        self._correction = [c + b - a for c, a, b in zip(self._correction, predicted, fused, strict=True)]

    def clear(self) -> None:
        """Forget everything (after a filter reset the old states are not the same trajectory)."""
        self._t.clear()
        self._pv.clear()

    def at(self, t_us: int) -> list[float] | None:
        """The stored state nearest to ``t_us``; None if ``t_us`` is outside what is kept."""
        t = self._t
        if not t or not t[0] <= t_us <= t[-1]:
            return None
        i = bisect_left(t, t_us)
        if i > 0 and t_us - t[i - 1] < t[i] - t_us:
            i -= 1
        return self._pv[i]

    def shift_since(self, t_us: int) -> list[float]:
        """``s_now − s_then``: what prediction alone moved p and v since ``t_us`` (zeros if not covered)."""
        then = self.at(t_us)
        if then is None:
            return [0.0] * 6
        now = self._pv[-1]
        return [a - b for a, b in zip(now, then, strict=True)]
