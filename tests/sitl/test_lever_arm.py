"""A GPS antenna 0.6 m forward of the IMU, on a circle (the vehicle turns): configured as
gps.antenna_offset_m, the estimate is as good as without an arm (seed 2, 32 s: horizontal 0.79
vs 0.80 m RMS, velocity 0.074 vs 0.075 m/s when measured); left out, it is worse (1.01 m, 0.148 m/s)."""

from mavnav.config import load_config
from mavnav.sitl.runner import SitlOptions, SitlRun
from tests.mavnav.bridge.harness import config_copy

ANTENNA_M = (0.6, 0.0, -0.2)


def fly(tmp_path, configured: tuple, antenna: tuple) -> dict:
    replace = {"[gps]\n": f"[gps]\nantenna_offset_m = {list(configured)}\n"}
    config = load_config(config_copy(tmp_path, replace))
    sim = SitlRun(config, SitlOptions("circle", 32.0, 0.0, 2, gcs="", status=False, gps_antenna_m=antenna))
    try:
        return sim.run()
    finally:
        sim.close()


def test_the_antenna_lever_arm_is_what_the_filter_needs(tmp_path):
    configured = fly(tmp_path / "a", ANTENNA_M, ANTENNA_M)
    ignored = fly(tmp_path / "b", (0.0, 0.0, 0.0), ANTENNA_M)
    key = "horizontal position m"
    # the arm turns with the vehicle: unmodelled, it is a 0.6 m error going round with the heading
    assert configured[key][0] < ignored[key][0] - 0.15, (configured[key], ignored[key])
    assert configured["velocity m/s"][0] < 0.7 * ignored["velocity m/s"][0]   # ω × r in the GPS velocity
