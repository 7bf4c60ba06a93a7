"""kill -9 during parameter writes and recording (fast: a few trials; `make soak`: 100)."""

import pytest

from tests.reliability.persistence import kill_params_writer, kill_recorder


def test_params_file_survives_kill_9(tmp_path):
    r = kill_params_writer(tmp_path, 10)
    assert r["readable"] == r["trials"]


def test_record_survives_kill_9(tmp_path):
    r = kill_recorder(tmp_path, 2)
    assert r["replayable"] == r["trials"] and r["frames_max"] > 0


@pytest.mark.soak
def test_params_file_survives_100_kills(tmp_path):
    r = kill_params_writer(tmp_path, 100)
    assert r["readable"] == 100


@pytest.mark.soak
def test_record_survives_100_kills(tmp_path):
    r = kill_recorder(tmp_path, 100)
    assert r["replayable"] == 100
