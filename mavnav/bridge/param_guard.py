"""Parameter safety: a live change that makes the filter reset within seconds is rolled back.

Every value inside its bounds is accepted by PARAM_SET, but combinations can still wreck the
filter (all σ at their minima: a reset every few hundred milliseconds). So each accepted change
opens a probation window of ``probation_us``; further changes extend it. If the filter fails
``resets`` times inside the window (divergence or GPS gate-timeout resets, ``Ekf.failure_resets``;
a sonar height re-admission is a measurement event, not a failure), every parameter goes back to
the last good set (the values before the window opened), which is persisted, broadcast and
reported. A window that passes
without that makes the current values the good set. Parameters written from the parameter file
at start-up are not on probation (there is no running filter to judge them by).
"""

from __future__ import annotations

PROBATION_US = 5_000_000
RESETS_TO_ROLL_BACK = 2        # one reset can be a GPS glitch's; two within seconds of a change are not


class ParamGuard:
    def __init__(self, probation_us: int = PROBATION_US, resets: int = RESETS_TO_ROLL_BACK) -> None:
        self._probation_us = probation_us
        self._resets = resets
        self._good: dict[str, float] | None = None
        self._until_us = 0
        self._resets_at_start = 0
        self.rollbacks = 0

    @property
    def on_probation(self) -> bool:
        return self._good is not None

    def before_change(self, values: dict[str, float], now_us: int, reset_counter: int) -> None:
        """Call with every value as it is before an accepted live change."""
        if self._good is None:
            self._good = dict(values)
            self._resets_at_start = reset_counter
        self._until_us = now_us + self._probation_us

    def check(self, now_us: int, reset_counter: int) -> tuple[dict[str, float], int] | None:
        """``(last good values, resets seen)`` when the change must be rolled back, else None."""
        if self._good is None:
            return None
        resets = reset_counter - self._resets_at_start
        if resets >= self._resets:
            good, self._good = self._good, None
            self.rollbacks += 1
            return good, resets
        if now_us >= self._until_us:
            self._good = None                  # the change proved itself
        return None
