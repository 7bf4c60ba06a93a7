"""Sensor health: freshness, fault messages on change, HEARTBEAT state and ODOMETRY quality.

Required sensors: the IMU (no estimate without it) and the GPS (without it position drifts).
The sonar is optional. A required sensor that goes silent makes the HEARTBEAT CRITICAL; every
change of a sensor's state is announced once in STATUSTEXT (rate limited by the bridge).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink2

from mavnav.estimator.ekf import Ekf

TIMEOUTS_US = {"imu": 100_000, "gps": 2_000_000, "sonar": 1_000_000}
REQUIRED = ("imu", "gps")


@dataclass
class SensorState:
    last_us: int | None = None
    alive: bool | None = None     # None until first decided


class Health:
    def __init__(self, notify) -> None:
        self._notify = notify
        self.sensors = {name: SensorState() for name in TIMEOUTS_US}
        self._last_reset_counter = 0

    def seen(self, sensor: str, t_us: int) -> None:
        self.sensors[sensor].last_us = t_us

    def update(self, now_us: int, ekf: Ekf) -> None:
        """Re-evaluate every sensor; announce changes; announce filter resets."""
        for name, state in self.sensors.items():
            alive = state.last_us is not None and now_us - state.last_us <= TIMEOUTS_US[name]
            if state.last_us is None and state.alive is None:
                continue            # never seen yet: nothing to announce
            if alive != state.alive:
                if state.alive is not None or not alive:
                    severity = mavlink2.MAV_SEVERITY_CRITICAL if name in REQUIRED else mavlink2.MAV_SEVERITY_WARNING
                    self._notify(mavlink2.MAV_SEVERITY_INFO if alive else severity,
                                 f"{name.upper()} {'recovered' if alive else 'lost'}")
                state.alive = alive
        if ekf.reset_counter != self._last_reset_counter:
            self._last_reset_counter = ekf.reset_counter
            self._notify(mavlink2.MAV_SEVERITY_WARNING, f"EKF reset {ekf.reset_counter}: {ekf.last_reset_reason}")

    def system_status(self, ekf: Ekf) -> int:
        if any(self.sensors[name].alive is False for name in REQUIRED):
            return mavlink2.MAV_STATE_CRITICAL
        if not ekf.initialized:
            return mavlink2.MAV_STATE_BOOT
        return mavlink2.MAV_STATE_ACTIVE

    def quality(self, ekf: Ekf) -> int:
        """ODOMETRY quality 0–100: falls with horizontal position σ (0 at ≥ 10 m) and while GPS is lost."""
        if not ekf.initialized:
            return -1
        p = ekf.P
        sigma = math.sqrt(max(p[0, 0], p[1, 1]))
        q = max(1, min(100, round(100 * (1.0 - sigma / 10.0))))
        if self.sensors["gps"].alive is False:
            q = max(1, q // 2)
        return q
