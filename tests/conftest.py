"""Shared test fixtures: paths to the repository, its config folder and ../shared/data."""

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
CONFIG_DIR = REPO / "config"
SHARED_DATA = REPO.parent / "shared" / "data"


@pytest.fixture(autouse=True)
def state_dir(tmp_path, monkeypatch) -> Path:
    """Every test (and every mavnav it starts) keeps its run-time state in its own tmp folder: nothing
    is written to the user's state folder or the repository."""
    path = tmp_path / "state"
    monkeypatch.setenv("MAVNAV_STATE_DIR", str(path))
    return path


@pytest.fixture
def repo() -> Path:
    return REPO


@pytest.fixture
def shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        pytest.skip("../shared/data is absent")
    return SHARED_DATA
