"""MAVLink routing, as mavlink-router and the autopilots do it (https://mavlink.io/en/guide/routing.html).

- Every link remembers the (system, component) pairs it has heard from (never our own, never
  component 0, which is not a valid source).
- A message without target fields, or with ``target_system`` 0, is a broadcast: it goes to
  every other link and is ours to process too.
- A message with a target goes only to the links where that target was heard (component 0:
  any component of that system); an unknown addressee gets nothing (counted as unroutable).
- It is ours when addressed to our system (or system 0, every system) and to our component or
  component 0: the routing guide's "components are expected to process ... broadcast messages".
- A message from our own (system, component) is a loop: dropped and counted.
- A frame the dialect does not know (pymavlink's ``UNKNOWN_<id>``) has no known target fields:
  it is forwarded as a broadcast, never handed to a handler.

``Route.addressed`` says the message named us (system ours or 0, component ours or 0); only such
messages reach the handlers that need a target (PARAM_*, COMMAND_*, FTP), so a PARAM_VALUE,
which has no target, never reaches the parameter server.
"""

from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink2

from mavnav.bridge.dialect_ext import timesync_target


@dataclass(frozen=True, slots=True)
class Route:
    forward_to: tuple        # links to send the frame on, unchanged
    local: bool              # ours to look at (broadcast or addressed to us)
    addressed: bool          # addressed to our system or 0, and to our component or component 0


def message_target(msg) -> tuple[int, int] | None:
    """``(target_system, target_component)`` of a message that has target fields, else None.

    A message with ``target_system`` but no ``target_component`` (SET_MODE, SET_HOME_POSITION)
    is for the whole system: component 0.
    """
    if isinstance(msg, mavlink2.MAVLink_unknown):
        return None
    if msg.get_type() == "TIMESYNC":          # its target is a MAVLink 2 extension our dialect lacks
        target = timesync_target(msg)
        return target if target != (0, 0) else None
    names = msg.fieldnames
    if "target_system" not in names:
        return None
    component = msg.target_component if "target_component" in names else 0
    return int(msg.target_system), int(component)


def frame_source(msg) -> tuple[int, int]:
    """(system, component) from the frame header (pymavlink leaves it unset on unknown messages)."""
    if isinstance(msg, mavlink2.MAVLink_unknown):
        buf = msg.get_msgbuf()
        if len(buf) >= 10 and buf[0] == mavlink2.PROTOCOL_MARKER_V2:
            return buf[5], buf[6]
        if len(buf) >= 6:
            return buf[3], buf[4]
        return 0, 0
    return msg.get_srcSystem(), msg.get_srcComponent()


class RouteTable:
    """Which (system, component) was heard on which link, and where a message goes."""

    def __init__(self, system_id: int, component_id: int) -> None:
        self.system_id, self.component_id = system_id, component_id
        self._heard: dict[int, set[tuple[int, int]]] = {}      # id(link) → sources heard there
        self.first_link: dict[tuple[int, int], object] = {}    # source → the first link it was heard on
        self.unroutable = 0

    def learn(self, link, source: tuple[int, int]) -> None:
        if source[1] == 0 or source == (self.system_id, self.component_id):
            return
        self._heard.setdefault(id(link), set()).add(source)
        self.first_link.setdefault(source, link)

    def heard(self, link, system: int, component: int = 0) -> bool:
        sources = self._heard.get(id(link), ())
        if component == 0:
            return any(s == system for s, _ in sources)
        return (system, component) in sources

    def route(self, msg, from_link, links: list) -> Route:
        target = message_target(msg)
        others = [link for link in links if link is not from_link]
        if target is None:
            return Route(tuple(others), True, False)
        system, component = target
        if system == 0:        # every system: forwarded everywhere, and ours if the component is
            return Route(tuple(others), True, component in (self.component_id, 0))
        addressed = system == self.system_id and component in (self.component_id, 0)
        if system == self.system_id and component == self.component_id:
            return Route((), True, True)
        forward = tuple(link for link in others if self.heard(link, system, component))
        if not forward and not addressed:
            self.unroutable += 1
        return Route(forward, addressed, addressed)
