"""The simulated sonar ranges from where it is mounted: 0.2 m above and 0.3 m ahead of the IMU (above:
the hover starts with the IMU 0.25 m over the ground, under the MB1242's 0.2 m minimum if lower).

Configured as sonar.offset_m, the filter's height is as good as with no arm; left out, the filter
takes the sonar's height for the IMU's and the down error carries the 0.2 m."""

from mavnav.config import load_config
from mavnav.sitl.runner import SitlOptions, SitlRun
from tests.mavnav.bridge.harness import config_copy

SONAR_M = (0.3, 0.0, -0.2)


def fly(tmp_path, configured: tuple, mounted: tuple) -> dict:
    replace = {"[sonar]\n": f"[sonar]\noffset_m = {list(configured)}\n"}
    config = load_config(config_copy(tmp_path, replace))
    sim = SitlRun(config, SitlOptions("hover", 20.0, 0.0, 1, gcs="", status=False, sonar_m=mounted))
    try:
        return sim.run()
    finally:
        sim.close()


def test_the_sonar_lever_arm_is_simulated_and_what_the_filter_needs(tmp_path):
    none = fly(tmp_path / "a", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    configured = fly(tmp_path / "b", SONAR_M, SONAR_M)
    ignored = fly(tmp_path / "c", (0.0, 0.0, 0.0), SONAR_M)
    key = "down position m"
    assert configured[key][0] < none[key][0] + 0.05, (configured[key], none[key])
    assert ignored[key][0] > configured[key][0] + 0.15, (ignored[key], configured[key])
