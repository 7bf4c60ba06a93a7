"""A rotated IMU board (imu.rotation, the fake mounted the same way) flies as well as an aligned one."""

import pytest

from mavnav.config import load_config
from mavnav.sitl.runner import SitlOptions, SitlRun
from tests.mavnav.bridge.harness import config_copy


def fly(tmp_path, rotation: str, mounting: str = "") -> dict:
    config = load_config(config_copy(tmp_path, {"[imu]\n": f'[imu]\nrotation = "{rotation}"\n'}))
    sim = SitlRun(config, SitlOptions("hover", 20.0, 0.0, 5, gcs="", status=False, imu_mounting=mounting))
    try:
        return sim.run()
    finally:
        sim.close()


@pytest.fixture(scope="module")
def aligned(tmp_path_factory):
    return fly(tmp_path_factory.mktemp("aligned"), "NONE")


@pytest.mark.parametrize("rotation", ["ROLL_180_YAW_90", "YAW_45"])
def test_a_rotated_board_gives_the_accuracy_of_an_aligned_one(tmp_path, aligned, rotation):
    rotated = fly(tmp_path, rotation)
    for key, (rms, _) in aligned.items():
        # the same seed and flight: only the chip's quantisation of the turned axes differs
        assert rotated[key][0] <= 1.25 * rms + 0.01, (key, rotated[key], aligned[key])


def test_a_board_mounted_rotated_but_configured_aligned_is_far_off(tmp_path, aligned):
    """The check above can fail: the same board with imu.rotation left at NONE."""
    wrong = fly(tmp_path, "NONE", mounting="ROLL_180_YAW_90")
    assert wrong["roll/pitch deg"][0] > 20 * aligned["roll/pitch deg"][0]
