"""Tell the autopilot where our local frame is, so it can fly global modes on our estimate.

Once our origin is fixed (the first good GPS fix, or the config's) and the autopilot is alive,
SET_GPS_GLOBAL_ORIGIN goes to it (and SET_HOME_POSITION at the same place if it has reported no
home), once per autopilot session: again after it rebooted or its link came back. Both autopilots
answer with GPS_GLOBAL_ORIGIN; without a matching one within ``retry_us`` we send again, up to
``attempts`` times, then say so. An autopilot that keeps another origin (ArduPilot refuses to move
an origin its EKF has already set) is reported once, with the distance.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from pymavlink.dialects.v20 import common as mavlink2

from mavnav.bridge.autopilot_view import AutopilotView

RETRY_US = 3_000_000
ATTEMPTS = 3
MATCH_M = 1.0
EARTH_RADIUS_M = 6_371_000.0


def origin_fields(lat_deg: float, lon_deg: float, alt_msl_m: float) -> tuple[int, int, int]:
    """MAVLink's origin encoding: degE7, degE7, mm above mean sea level."""
    return round(lat_deg * 1e7), round(lon_deg * 1e7), round(alt_msl_m * 1000)


def distance_m(a: tuple[int, int, int], b: tuple[int, int, int]) -> float:
    """Approximate distance between two encoded origins (small-angle; for a report, not navigation)."""
    dlat = math.radians((a[0] - b[0]) / 1e7)
    dlon = math.radians((a[1] - b[1]) / 1e7) * math.cos(math.radians(a[0] / 1e7))
    return math.sqrt((EARTH_RADIUS_M * dlat) ** 2 + (EARTH_RADIUS_M * dlon) ** 2 + ((a[2] - b[2]) / 1000) ** 2)


class OriginSender:
    def __init__(self, view: AutopilotView, notify: Callable[[int, str], None], retry_us: int = RETRY_US,
                 attempts: int = ATTEMPTS) -> None:
        self._view, self._notify = view, notify
        self._retry_us, self._attempts = retry_us, attempts
        self._session = 0            # the autopilot session our current attempts belong to
        self._tries = 0
        self._next_us = 0
        self._done_session = -1
        self.confirmed = False
        self.sent = 0

    def due(self, now_us: int, origin: tuple[int, int, int] | None, time_usec: int) -> list:
        """The messages to send now (to the autopilot), if any."""
        view = self._view
        if origin is None or not view.alive(now_us):
            return []
        if view.sessions != self._session:
            self._session, self._tries, self._next_us, self.confirmed = view.sessions, 0, 0, False
        if self._done_session == self._session:
            return []
        if view.origin is not None and self._tries > 0:
            self._check(origin, view.origin)
            return []
        if now_us < self._next_us:
            return []
        if self._tries >= self._attempts:
            self._done_session = self._session
            self._notify(mavlink2.MAV_SEVERITY_WARNING, "autopilot did not confirm our origin")
            return []
        self._tries += 1
        self._next_us = now_us + self._retry_us
        self.sent += 1
        lat, lon, alt = origin
        out = [mavlink2.MAVLink_set_gps_global_origin_message(view.system_id, lat, lon, alt, time_usec)]
        # ask for its origin back: the reply after this send is the answer to it
        view.origin = None
        out.append(mavlink2.MAVLink_command_long_message(view.system_id, view.component_id,
                                                         mavlink2.MAV_CMD_REQUEST_MESSAGE, 0,
                                                         mavlink2.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, 0, 0, 0, 0, 0, 0))
        if not view.has_home:
            out.append(mavlink2.MAVLink_set_home_position_message(view.system_id, lat, lon, alt, 0.0, 0.0, 0.0,
                                                                  [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, time_usec))
        return out

    def _check(self, ours: tuple[int, int, int], theirs: tuple[int, int, int]) -> None:
        self._done_session = self._session
        off = distance_m(ours, theirs)
        if off <= MATCH_M:
            self.confirmed = True
            self._notify(mavlink2.MAV_SEVERITY_INFO, "origin set on the autopilot")
        else:
            self._notify(mavlink2.MAV_SEVERITY_WARNING, f"autopilot keeps another origin, {off:.0f} m from ours")
