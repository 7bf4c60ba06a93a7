"""The MAVLink parameter protocol for our component, as a small state machine.

- PARAM_REQUEST_LIST: every parameter, with the real ``param_index``/``param_count``, paced:
  :meth:`ParamServer.due` gives at most one PARAM_VALUE, and none sooner than ``pace_us`` after
  the previous one; the loop asks every ≈ 10 ms. A burst would be lost: PX4 forwards a GCS's
  download through a small buffer and dropped 4 of our 18 values when they came all at once.
- PARAM_REQUEST_READ: by index, or by name when the index is −1.
- PARAM_SET: validated against the schema, applied to the running system at once (the
  estimator swaps all its values atomically between two steps), answered with PARAM_VALUE and
  persisted. A refused one (NaN, inf, ≤ 0 sigma, out of bounds, not REAL32) is answered with
  PARAM_VALUE carrying the unchanged value plus a STATUSTEXT saying why. An unknown name has no
  value to send back, so it gets the STATUSTEXT only (a PARAM_VALUE would make a ground station
  believe the parameter exists); sent to component 0 it is another component's parameter
  (MAVProxy sets the autopilot's that way) and gets nothing.
- Only messages addressed to our system (or 0) and to our component (or component 0) are handled; the
  router (``routing.py``) decides that, and :meth:`ParamServer.for_us` checks again without
  assuming the message has target fields (PARAM_VALUE and PARAM_EXT_* have none).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable

from pymavlink.dialects.v20 import common as mavlink2

from mavnav.bridge import convert, messages
from mavnav.estimator.params import ParamError, ParamSpec, check_value

PACE_US = 8_000          # the loop calls due() every ≈ 9.8 ms: one value per call


class ParamServer:
    """Parameters ``specs`` read by ``get`` and changed (validated first) by ``apply``.

    Parameters
    ----------
    specs : the parameters in index order
    get : name → current value
    apply : ``{name: value}`` → None; raises :class:`ParamError` to refuse
    persist : called with every value after an accepted change
    notify : (severity, text) for STATUSTEXT
    """

    def __init__(self, system_id: int, component_id: int, specs: list[ParamSpec], get: Callable[[str], float],
                 apply: Callable[[dict[str, float]], None], persist: Callable[[dict[str, float]], None],
                 notify: Callable[[int, str], None], pace_us: int = PACE_US, signed_only: bool = False) -> None:
        self.system_id, self.component_id = system_id, component_id
        self.specs = list(specs)
        self._index = {s.name: i for i, s in enumerate(self.specs)}
        self._get, self._apply, self._persist, self._notify = get, apply, persist, notify
        self._pace_us = pace_us
        self._signed_only = signed_only     # mavlink.param_write = "signed-only"
        self._queue: deque[int] = deque()
        self._next_us = 0
        self.accepted = 0
        self.refused = 0
        self.save_failures = 0

    def values(self) -> dict[str, float]:
        return {s.name: self._get(s.name) for s in self.specs}

    def for_us(self, msg) -> bool:
        return (getattr(msg, "target_system", None) in (self.system_id, 0)
                and getattr(msg, "target_component", None) in (self.component_id, 0))

    def handle(self, msg, now_us: int) -> list:
        """Answer one PARAM_* message; returns messages to send now."""
        if not self.for_us(msg):
            return []
        kind = msg.get_type()
        if kind == "PARAM_REQUEST_LIST":
            self._queue.extend(i for i in range(len(self.specs)) if i not in self._queue)
            return []
        if kind == "PARAM_REQUEST_READ":
            index = msg.param_index
            if index < 0:
                index = self._index.get(convert.param_name(msg.param_id), -1)
            return [self._value(index)] if 0 <= index < len(self.specs) else []
        if kind == "PARAM_SET":
            return self._set(msg)
        return []

    def due(self, now_us: int) -> list:
        """The next PARAM_VALUE of a running list download, if one may go now (at most one)."""
        if not self._queue or now_us < self._next_us:
            return []
        self._next_us = now_us + self._pace_us
        return [self._value(self._queue.popleft())]

    def _value(self, index: int):
        spec = self.specs[index]
        return messages.param_value(spec.name, self._get(spec.name), len(self.specs), index)

    def _set(self, msg) -> list:
        name = convert.param_name(msg.param_id)
        index = self._index.get(name)
        if index is None:
            if msg.target_component != self.component_id:
                return []                # to every component: another one's parameter, not unknown
            self.refused += 1
            self._notify(mavlink2.MAV_SEVERITY_WARNING, f"PARAM_SET {name}: unknown parameter")
            return []
        spec = self.specs[index]
        value = msg.param_value
        old = self._get(name)
        if self._signed_only and not msg.get_signed():     # set only by the codec, for a verified signature
            self.refused += 1
            self._notify(mavlink2.MAV_SEVERITY_WARNING, f"PARAM_SET {name} refused: not signed (param_write)")
            return [self._value(index)]
        try:
            if msg.param_type != mavlink2.MAV_PARAM_TYPE_REAL32:
                raise ParamError(f"{name}: type {msg.param_type}, not REAL32")
            if not math.isfinite(value):
                raise ParamError(f"{name}={value} not finite")
            value = check_value(spec, _snap_to_bounds(spec, value))
            self._apply({name: value})
        except ParamError as exc:
            self.refused += 1
            self._notify(mavlink2.MAV_SEVERITY_WARNING, f"rejected {exc}")
            return [self._value(index)]
        try:
            self._persist(self.values())
        except OSError as exc:           # full disk, state folder gone: keep flying on the old value
            self._apply({name: old})
            self.refused += 1
            self.save_failures += 1
            self._notify(mavlink2.MAV_SEVERITY_WARNING, f"PARAM_SET {name} not saved, kept old: "
                                                        f"{exc.strerror or exc}")
            return [self._value(index)]
        self.accepted += 1
        return [self._value(index)]


def _snap_to_bounds(spec: ParamSpec, value: float) -> float:
    """A bound sent as REAL32 arrives a few ULP off (0.01 → 0.0099999998): treat it as the bound."""
    for bound in (spec.min, spec.max):
        if abs(value - bound) <= 1e-6 * max(abs(bound), 1e-30):
            return bound
    return value
