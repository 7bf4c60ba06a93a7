"""Fault injection on a SITL run: timed actions on the loop, then what the bridge said and did."""

from __future__ import annotations

from dataclasses import dataclass

from mavnav.config import load_config
from sitl.runner import SitlOptions, SitlRun
from tests.mavnav.mavlink.harness import config_copy


@dataclass
class FaultRun:
    sim: SitlRun
    table: dict
    texts: list[str]
    heartbeats: list[tuple[int, int]]    # (arrival µs, system_status)
    odometry: list


def run_with_faults(tmp_path, scenario: str, seconds: float, actions=(), seed: int = 7, wrap=None) -> FaultRun:
    """``actions``: (scenario time s, callable(sim)); ``wrap(sim)`` may patch the run before it starts."""
    config = load_config(config_copy(tmp_path))
    sim = SitlRun(config, SitlOptions(scenario, seconds, 0.0, seed, gcs="", status=False))
    start = sim.clock.now_us()
    for t_s, action in actions:
        sim.loop.every(1e15, lambda action=action: action(sim), start + round(t_s * 1e6), priority=0)
    if wrap is not None:
        wrap(sim)
    try:
        table = sim.run()
        sim.autopilot.pump()
    finally:
        sim.close()
    ap = sim.autopilot
    texts = [m.text for m in ap.of("STATUSTEXT")]
    heartbeats = [(t, m.system_status) for t, m in ap.received
                  if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 191]
    return FaultRun(sim, table, texts, heartbeats, ap.of("ODOMETRY"))
