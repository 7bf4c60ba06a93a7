"""kill -9 in the middle of parameter writes and recording (fast: a few trials; `make soak`: 100)."""

import pytest

from tests.reliability.persistence import kill_params_writer, kill_recorder


def test_params_file_survives_kill_9_mid_write(tmp_path):
    r = kill_params_writer(tmp_path, 8)
    assert r["readable"] == r["trials"]


def test_an_in_place_writer_fails_the_same_check(tmp_path):
    """The negative control: the kill lands mid-write, so a non-atomic save is caught."""
    r = kill_params_writer(tmp_path, 4, writer="in-place")
    assert r["readable"] == 0


def test_record_survives_kill_9_mid_flush(tmp_path):
    r = kill_recorder(tmp_path, 2)
    assert r["replayable"] == r["trials"] and r["frames_min"] > 0


@pytest.mark.soak
def test_params_file_survives_100_kills(tmp_path):
    r = kill_params_writer(tmp_path, 100)
    assert r["readable"] == 100


@pytest.mark.soak
def test_record_survives_100_kills(tmp_path):
    r = kill_recorder(tmp_path, 100)
    assert r["replayable"] == 100
