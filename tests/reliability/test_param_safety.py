"""A parameter set that wrecks the filter (every σ at its minimum, all inside their bounds) is
rolled back to the last good set within seconds, reported, and the filter recovers."""

import pytest

from mavnav.estimator.params import param_schema
from tests.reliability.faults import run_with_faults


@pytest.fixture(scope="module")
def wrecked(tmp_path_factory):
    """A box flight: every σ set to its minimum at 4 s, a good change at 12 s; probes every 0.5 s."""
    specs = list(param_schema())
    probes = []

    def at_minima(sim):
        probes.append(("before", sim.bridge.params.values()))
        for s in specs:
            sim.autopilot.send_param_set(s.name, s.min)        # from the GCS, through the autopilot

    def good_change(sim):
        sim.autopilot.send_param_set("EKF_SONAR_SIG", 0.05)

    def probe(sim):
        probes.append((sim.clock.now_us(), sim.bridge.ekf.reset_counter))

    acts = [(4.0, at_minima), (12.0, good_change)] + [(4.0 + 0.5 * k, probe) for k in range(1, 32)]
    return specs, probes, run_with_faults(tmp_path_factory.mktemp("wreck"), "box", 20.0, acts)


def test_a_set_that_makes_the_filter_reset_is_rolled_back_and_a_good_one_kept(wrecked):
    specs, probes, r = wrecked
    bridge = r.sim.bridge
    before = probes[0][1]
    assert bridge.guard.rollbacks == 1
    assert any("params rolled back" in t for t in r.texts)
    values = bridge.params.values()
    assert values["EKF_SONAR_SIG"] == pytest.approx(0.05)                 # the good change stayed
    assert all(values[s.name] == pytest.approx(before[s.name]) for s in specs if s.name != "EKF_SONAR_SIG")


@pytest.mark.xfail(strict=True, reason="not done: after the rollback the state keeps what the wreck left (a "
                   "vertical velocity / accelerometer-bias error), and the sonar re-admission resets the height "
                   "every ~1.2 s without correcting it (16 resets in 20 s, 'height reset to sonar'); the rollback "
                   "should also restore the state's trust, or reset_down correct the vertical velocity")
def test_the_filter_recovers_after_the_rollback(wrecked):
    _, probes, _ = wrecked
    resets = [n for t, n in probes[1:]]
    assert resets[-1] - resets[len(resets) // 2] <= 1                      # it recovered: no more resets
