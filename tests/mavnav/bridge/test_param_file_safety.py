"""The parameter file: saves never write through a planted symlink or into a FIFO; a file that cannot
be used stops start-up with one clear error, the same one `mavnav config check` gives."""

import os

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from mavnav.bridge.param_store import load_values, save_values
from mavnav.cli import main
from tests.mavnav.bridge.harness import config_copy, deadline, drive, gcs_bridge

REAL32 = mavlink2.MAV_PARAM_TYPE_REAL32


def test_a_planted_symlink_is_never_written_through(tmp_path, state_dir):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    with gcs_bridge(tmp_path) as (gcs, link, clock, bridge):
        drive(bridge, clock, 1.5, peers=[gcs])
        state_dir.mkdir(parents=True, exist_ok=True)
        os.symlink(victim, state_dir / "sitl-params.toml")                      # the file itself
        os.symlink(victim, state_dir / f".sitl-params.toml.{os.getpid()}.tmp")  # and the temp name
        gcs.mav.param_set_send(1, 191, b"EKF_SONAR_SIG", 0.05, REAL32)
        drive(bridge, clock, 1.0, peers=[gcs], pump_every_s=0.01)
        gcs.drain(0.2)
        assert victim.read_text() == "precious\n"
        assert bridge.ekf.params.sonar_sigma_m == pytest.approx(0.01)            # not saved: old value kept
        assert any("not saved" in m.text for m in gcs.of("STATUSTEXT"))
    (state_dir / "sitl-params.toml").unlink()
    save_values(state_dir / "sitl-params.toml", {"EKF_SONAR_SIG": 0.05})       # the temp symlink is replaced
    assert victim.read_text() == "precious\n" and load_values(state_dir / "sitl-params.toml") == {"EKF_SONAR_SIG": 0.05}


@pytest.mark.parametrize("kind", ["fifo", "symlink", "directory", "bad value"])
def test_an_unusable_params_file_is_one_clear_error_at_start_the_same_as_config_check(tmp_path, state_dir,
                                                                                      capsys, kind):
    config = config_copy(tmp_path)
    state_dir.mkdir(parents=True, exist_ok=True)
    target = state_dir / "sitl-params.toml"
    if kind == "fifo":
        os.mkfifo(target)
    elif kind == "symlink":
        (tmp_path / "elsewhere.toml").write_text("EKF_SONAR_SIG = 0.05\n")
        os.symlink(tmp_path / "elsewhere.toml", target)
    elif kind == "directory":
        target.mkdir()
    else:
        target.write_text("EKF_SONAR_SIG = -3.0\n")
    with deadline(20.0, f"start-up with a {kind} as the params file"):
        assert main(["config", "check", str(config)]) == 1
        checked = capsys.readouterr().out.strip()
        assert main(["sitl", "--config", str(config), "--duration", "1", "--speedup", "max", "--gcs", ""]) == 1
        started = capsys.readouterr().err.strip()
    assert checked.startswith("error: ") and checked.count("\n") == 0 and str(target) in checked
    assert started.splitlines()[-1] == checked
