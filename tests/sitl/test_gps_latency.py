"""GPS latency in SITL: the simulated LS20031 delivers each fix 100 ms after the instant it
describes (gps.latency_ms = 100, the driver stamps it back). With delayed-horizon fusion
(estimator.delayed_horizon = true) the filter fuses it at that instant and the outputs are
predicted to the present; fused as it arrives, the estimate trails the vehicle. Circle, 32 s,
seed 2, when measured: horizontal 0.81 vs 0.89 m RMS, velocity 0.081 vs 0.149 m/s, roll/pitch
0.26 vs 0.33°, yaw 0.22 vs 0.47° (the measurement-shift form, the default: 0.80 m, 0.072 m/s,
0.28°, 0.21°)."""

from mavnav.config import load_config
from mavnav.sitl.runner import SitlOptions, SitlRun
from tests.mavnav.bridge.harness import config_copy


def fly(tmp_path, compensate: bool) -> dict:
    replace = {"delayed_horizon = false": "delayed_horizon = true"} if compensate else \
        {"gps_delay_compensation = true": "gps_delay_compensation = false"}
    config = load_config(config_copy(tmp_path, replace))
    assert config.gps.latency_ms == 100.0 and config.estimator.delayed_horizon == compensate
    sim = SitlRun(config, SitlOptions("circle", 32.0, 0.0, 2, gcs="", status=False))
    try:
        return sim.run()
    finally:
        sim.close()


def test_a_late_gps_costs_less_with_the_delayed_horizon(tmp_path):
    horizon = fly(tmp_path / "a", True)
    arriving = fly(tmp_path / "b", False)
    for key in ("horizontal position m", "velocity m/s", "yaw deg"):
        assert horizon[key][0] < arriving[key][0], (key, horizon[key], arriving[key])
    assert horizon["velocity m/s"][0] < 0.7 * arriving["velocity m/s"][0]
