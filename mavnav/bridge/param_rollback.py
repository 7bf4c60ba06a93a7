"""The bridge's parameter probation: a live change goes on trial, a wrecking one is rolled back
and the filter restored to a state the autopilot can trust.

Rolling the parameters back is not enough: by then the bad set has left the state wrong (all σ
at their minima: an attitude 20° off, a vertical velocity error growing to 6 m/s) and the
covariance so small that the sensors are gated out, so the good parameters alone never correct
it (the sonar re-admission then reset the height every ~1.2 s). So when a change opens a
probation window, the pipeline as it was (filter state and covariance, alignment, sonar and
baro bookkeeping) is copied, and every raw sample the bridge sees afterwards is kept. A
rollback replays those samples through the copy with the good parameters, which is the filter
that the good set would have given had the change never been made; it replaces the live one,
and ``reset_counter`` goes on from the live filter's plus one so the autopilot re-baselines on
the jump (ODOMETRY's reset_counter, as after any EKF reset). The origin is the copy's, the same
one the autopilot already holds.

Bounds: at most :data:`MAX_REPLAY_SAMPLES` samples are kept (≈ 9.5 s at the ADIS16407's
819.2 Hz with GPS and sonar, two probation windows); a window extended beyond that drops the
copy, and a rollback without one restarts the filter (:meth:`Bridge.restart_filter`: it aligns
again, in flight from the GPS velocity; in the wreck test that leaves the height 0.23 m off
instead of 0.02 m). The replay stalls the loop once: 2 691 samples (3.3 s) took 77 ms on the
development machine, so the cap bounds it to ≈ 0.25 s there (more on a slower board); the copy
taken when a window opens costs ≈ 2.5 ms.
"""

from __future__ import annotations

import copy

from pymavlink.dialects.v20 import common as mavlink2

from mavnav.bridge import messages
from mavnav.bridge.param_guard import ParamGuard

MAX_REPLAY_SAMPLES = 8_192


class FilterSnapshot:
    """A copy of the pipeline taken before a change, and the raw samples seen since (in order)."""

    def __init__(self, pipeline) -> None:
        on_status, pipeline.on_status = pipeline.on_status, None    # the callback holds the bridge: not copied
        try:
            self.pipeline = copy.deepcopy(pipeline)
        finally:
            pipeline.on_status = on_status
        self.samples: list[tuple[str, object]] = []
        self.overflowed = False
        self._failures_at_copy = self.pipeline.ekf.failure_resets

    def add(self, kind: str, sample) -> None:
        if self.overflowed:
            return
        if len(self.samples) >= MAX_REPLAY_SAMPLES:
            self.overflowed, self.samples = True, []       # too long to replay: give the memory back
            return
        self.samples.append((kind, sample))

    def replayed(self, live):
        """The copy brought up to now through the kept samples; ``live``'s callback, stats and counters."""
        restored = self.pipeline
        feed = {"imu": restored.on_imu, "gps": restored.on_gps, "range": restored.on_range}
        for kind, sample in self.samples:
            feed[kind](sample)
        restored.events.clear()                 # what it saw again was reported live already
        restored.on_status = live.on_status
        ekf, old = restored.ekf, live.ekf
        ekf.failure_resets = old.failure_resets + ekf.failure_resets - self._failures_at_copy
        ekf.reset_counter = old.reset_counter + 1
        ekf.last_reset_reason = "params rolled back: state replayed with the good set"
        return restored


class ParamProbation:
    """Wires :class:`ParamGuard` into a :class:`mavnav.bridge.bridge.Bridge`: the change hook, the
    sample hooks (it sits in ``bridge.recorders``), the check on every tick and the rollback."""

    def __init__(self, bridge, guard: ParamGuard | None = None) -> None:
        self._bridge = bridge
        self.guard = guard or ParamGuard()
        self._snapshot: FilterSnapshot | None = None
        self._rolling_back = False
        self.restored = 0             # rollbacks that replayed the copy (the others restarted the filter)

    # -- the bridge's hooks --------------------------------------------------------------------
    def before_change(self) -> None:
        """Call before an accepted change is swapped in."""
        b = self._bridge
        if self._rolling_back or not b.ekf.initialized:
            return
        if not self.guard.on_probation:
            self._snapshot = FilterSnapshot(b.pipeline)
        self.guard.before_change(b.params.values(), b.clock.now_us(), b.ekf.failure_resets)

    def forget(self) -> None:
        """The filter was replaced (a restart by command): the copy no longer matches it."""
        self._snapshot = None

    def imu(self, sample) -> None:
        if self._snapshot is not None:
            self._snapshot.add("imu", sample)

    def gps(self, fix) -> None:
        if self._snapshot is not None:
            self._snapshot.add("gps", fix)

    def range(self, sample) -> None:
        if self._snapshot is not None:
            self._snapshot.add("range", sample)

    def check(self, now_us: int) -> None:
        """On every tick: roll back if the change failed, drop the copy once it proved itself."""
        b = self._bridge
        rollback = self.guard.check(now_us, b.ekf.failure_resets)
        if rollback is not None:
            self._roll_back(*rollback)
        elif not self.guard.on_probation:
            self._snapshot = None

    # -- the rollback --------------------------------------------------------------------------
    def _roll_back(self, good: dict[str, float], resets: int) -> None:
        """Back to the last good parameters and a filter that never saw the bad ones: applied,
        persisted, broadcast, reported."""
        b = self._bridge
        changed = [name for name, value in good.items() if b.param_value(name) != value]
        snapshot, self._snapshot = self._snapshot, None
        self._rolling_back = True
        try:
            if snapshot is not None and not snapshot.overflowed:
                b.replace_pipeline(snapshot.replayed(b.pipeline))
                self.restored += 1
            else:
                b.restart_filter()
                b.ekf.last_reset_reason = "params rolled back: filter restarted (no copy to replay)"
            b.apply_params(good)
        finally:
            self._rolling_back = False
        b.notify(mavlink2.MAV_SEVERITY_CRITICAL, f"params rolled back: {resets} EKF resets after change")
        try:
            b.persist_params()
        except OSError as exc:
            b.notify(mavlink2.MAV_SEVERITY_WARNING, f"params rollback not saved: {exc.strerror or exc}")
        names = [s.name for s in b.params.specs]
        for name in changed:
            b.send(messages.param_value(name, b.param_value(name), len(names), names.index(name)))
