"""A failed parameter save (full disk, state folder gone) keeps the old value, answers PARAM_SET with
it, says why in a STATUSTEXT, and the bridge flies on."""

import resource
import shutil
import signal
from contextlib import contextmanager

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from tests.mavnav.bridge.harness import drive, gcs_bridge

REAL32 = mavlink2.MAV_PARAM_TYPE_REAL32


@contextmanager
def disk_full_for_this_process(limit_bytes: int = 16):
    """RLIMIT_FSIZE: every write past ``limit_bytes`` fails with EFBIG, as a full disk fails with ENOSPC."""
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    old = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        signal.signal(signal.SIGXFSZ, old)


def set_and_collect(gcs, bridge, clock, value):
    gcs.received.clear()
    gcs.mav.param_set_send(1, 191, b"EKF_SONAR_SIG", value, REAL32)
    drive(bridge, clock, 1.0, peers=[gcs], pump_every_s=0.01)
    gcs.drain(0.2)
    return [m.param_value for m in gcs.of("PARAM_VALUE") if m.param_id == "EKF_SONAR_SIG"], \
        [m.text for m in gcs.of("STATUSTEXT")]


@pytest.mark.parametrize("failure", ["full disk", "state folder is a file"])
def test_a_failed_save_keeps_the_old_value_says_why_and_flies_on(tmp_path, state_dir, failure):
    with gcs_bridge(tmp_path) as (gcs, link, clock, bridge):
        drive(bridge, clock, 1.5, peers=[gcs])
        answers, _ = set_and_collect(gcs, bridge, clock, 0.05)          # a good save first
        assert answers == [pytest.approx(0.05)]
        saved = (state_dir / "sitl-params.toml").read_bytes()
        if failure == "full disk":
            with disk_full_for_this_process():
                answers, texts = set_and_collect(gcs, bridge, clock, 0.07)
        else:
            shutil.rmtree(state_dir)
            state_dir.write_text("not a folder")
            answers, texts = set_and_collect(gcs, bridge, clock, 0.07)
        assert answers == [pytest.approx(0.05)]                            # the old value, answered
        assert bridge.ekf.params.sonar_sigma_m == pytest.approx(0.05)      # and still in the filter
        assert "EKF_SONAR_SIG not saved, kept old" in "".join(texts), texts        # (chunks joined)
        if failure == "full disk":
            assert (state_dir / "sitl-params.toml").read_bytes() == saved  # the file is still the old one
            assert not list(state_dir.glob(".*.tmp"))
        odometry = bridge.stats.sent["ODOMETRY"]
        drive(bridge, clock, 1.0, peers=[gcs])
        assert bridge.stats.sent["ODOMETRY"] - odometry >= 29              # it flies on
