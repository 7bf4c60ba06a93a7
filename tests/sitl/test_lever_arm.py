"""Lever arms, simulated and configured.

A GPS antenna 0.6 m forward of the IMU, on a circle (the vehicle turns): configured as
gps.antenna_offset_m, the estimate is as good as without an arm (seed 2, 32 s: horizontal 0.79
vs 0.80 m RMS, velocity 0.074 vs 0.075 m/s when measured); left out, it is worse (1.01 m, 0.148 m/s).

The simulated sonar ranges from where it is mounted: 0.2 m above and 0.3 m ahead of the IMU (above:
the hover starts with the IMU 0.25 m over the ground, under the MB1242's 0.2 m minimum if lower).
Configured as sonar.offset_m, the filter's height is as good as with no arm; left out, the filter
takes the sonar's height for the IMU's and the down error carries the 0.2 m."""

from mavnav.config import load_config
from mavnav.sitl.runner import SitlOptions, SitlRun
from tests.mavnav.bridge.harness import config_copy

ANTENNA_M = (0.6, 0.0, -0.2)
SONAR_M = (0.3, 0.0, -0.2)
NONE = (0.0, 0.0, 0.0)


def fly(tmp_path, section: str, key: str, configured: tuple, scenario: str, seconds: float, seed: int,
        **mounted) -> dict:
    """A SITL run with ``[section] key = configured`` and the simulated arm ``mounted`` (SitlOptions)."""
    replace = {f"[{section}]\n": f"[{section}]\n{key} = {list(configured)}\n"}
    config = load_config(config_copy(tmp_path, replace))
    sim = SitlRun(config, SitlOptions(scenario, seconds, 0.0, seed, gcs="", status=False, **mounted))
    try:
        return sim.run()
    finally:
        sim.close()


def fly_antenna(tmp_path, configured: tuple, antenna: tuple) -> dict:
    return fly(tmp_path, "gps", "antenna_offset_m", configured, "circle", 32.0, 2, gps_antenna_m=antenna)


def fly_sonar(tmp_path, configured: tuple, sonar: tuple) -> dict:
    return fly(tmp_path, "sonar", "offset_m", configured, "hover", 20.0, 1, sonar_m=sonar)


def test_the_antenna_lever_arm_is_what_the_filter_needs(tmp_path):
    configured = fly_antenna(tmp_path / "a", ANTENNA_M, ANTENNA_M)
    ignored = fly_antenna(tmp_path / "b", NONE, ANTENNA_M)
    key = "horizontal position m"
    # the arm turns with the vehicle: unmodelled, it is a 0.6 m error going round with the heading
    assert configured[key][0] < ignored[key][0] - 0.15, (configured[key], ignored[key])
    assert configured["velocity m/s"][0] < 0.7 * ignored["velocity m/s"][0]   # ω × r in the GPS velocity


def test_the_sonar_lever_arm_is_simulated_and_what_the_filter_needs(tmp_path):
    none = fly_sonar(tmp_path / "a", NONE, NONE)
    configured = fly_sonar(tmp_path / "b", SONAR_M, SONAR_M)
    ignored = fly_sonar(tmp_path / "c", NONE, SONAR_M)
    key = "down position m"
    assert configured[key][0] < none[key][0] + 0.05, (configured[key], none[key])
    assert ignored[key][0] > configured[key][0] + 0.15, (ignored[key], configured[key])
