"""A signing timestamp that cannot be saved is said once, as a STATUSTEXT warning, and its end once:
a real bridge signing to a pymavlink GCS, its state folder made unwritable for real."""

import contextlib
import os
import shutil
import subprocess
import time

import pytest

import mavnav.bridge.app as app
from mavnav.bridge.signing import PERSIST_AHEAD, SIGNING_EPOCH_US
from mavnav.bridge.signing_notice import CLEAR_US
from tests.mavnav.bridge.harness import joined_texts
from tests.mavnav.bridge.test_signing import pump, two_links

NOT_SAVED = "signing timestamp not saved"
BEYOND = "signed beyond the saved timestamp"
SAVED_AGAIN = "signing timestamp saved again"


@contextlib.contextmanager
def unwritable(folder):
    """No file can be created or renamed in ``folder``: chmod for a user, the immutable flag for root
    (which chmod does not stop)."""
    if os.geteuid() != 0:
        folder.chmod(0o555)
        undo = ["chmod", "755", str(folder)]
    elif shutil.which("chattr") and subprocess.run(["chattr", "+i", str(folder)], capture_output=True).returncode == 0:
        undo = ["chattr", "-i", str(folder)]
    else:
        pytest.skip("root without a working chattr: no way to make a folder unwritable here")
    try:
        yield
    finally:
        subprocess.run(undo, check=True)


def wait_for(condition, seconds: float, what: str) -> None:
    """Real time for the writer thread (it retries every second); a guard, not a timing claim."""
    end = time.monotonic() + seconds
    while not condition():
        assert time.monotonic() < end, what
        time.sleep(0.02)


def test_an_unwritable_state_folder_is_reported_once_and_its_recovery_once(tmp_path, state_dir, monkeypatch):
    wall = [SIGNING_EPOCH_US + 11 * 365 * 86_400 * 10**6]
    monkeypatch.setattr(app, "wall_time_us", lambda: wall[0])        # the signer's wall clock, stepped
    state_dir.mkdir(parents=True, exist_ok=True)
    _, autopilot, gcs, clock, bridge = two_links(tmp_path)
    signer, peers = bridge.codec.signer, [autopilot, gcs]

    def texts(needle):
        return [t for t in joined_texts(gcs.of("STATUSTEXT")) if needle in t]

    try:
        pump(bridge, clock, peers, 1.0)
        assert signer.persist_errors == 0 and not texts("signing")
        with unwritable(state_dir):
            wall[0] += PERSIST_AHEAD * 10 * 2 // 3              # 40 s on: past the renewal point
            pump(bridge, clock, peers, 0.5)
            wait_for(lambda: signer.persist_errors >= 1, 5.0, "the renewal was not even tried")
            pump(bridge, clock, peers, 1.0)
            assert len(texts(NOT_SAVED)) == 1
            assert "signing-timestamp" in texts(NOT_SAVED)[0] or str(state_dir) in texts(NOT_SAVED)[0]
            assert not texts(BEYOND)
            wall[0] += PERSIST_AHEAD * 10 // 2                  # 30 s more: past the saved window
            pump(bridge, clock, peers, 0.5)
            wait_for(lambda: signer.persist_errors >= 3, 5.0, "the writer stopped retrying")
            pump(bridge, clock, peers, 1.0)
            assert signer.beyond_reserve > 0
            assert len(texts(NOT_SAVED)) == 1 and len(texts(BEYOND)) == 1      # once each, not per retry
        wait_for(lambda: signer.reserve.durable > signer.timestamp, 5.0, "the folder came back, the file did not")
        pump(bridge, clock, peers, CLEAR_US / 1e6 / 2)
        assert not texts(SAVED_AGAIN)                           # hysteresis: not at the first good write
        pump(bridge, clock, peers, CLEAR_US / 1e6 / 2 + 1.0)
        assert len(texts(SAVED_AGAIN)) == 1
        assert len(texts(NOT_SAVED)) == 1
    finally:
        for p in peers:
            p.close()
        for link in bridge.links:
            link.close()


def test_the_notices_themselves_come_once_per_episode(tmp_path):
    """SigningNotices alone (the STATUSTEXT queue also folds repeats: this checks ours, not its)."""
    from mavnav.bridge.signing import Signer
    from mavnav.bridge.signing_notice import SigningNotices

    folder = tmp_path / "state"
    folder.mkdir()
    wall = [SIGNING_EPOCH_US + 11 * 365 * 86_400 * 10**6]
    signer = Signer(os.urandom(32), lambda: wall[0], folder / "signing-timestamp")
    notices, said, now_us = SigningNotices(signer), [], 0
    with unwritable(folder):
        wall[0] += PERSIST_AHEAD * 10 * 2 // 3
        signer.next_timestamp()
        for retry in range(1, 4):                           # a check after each refused retry
            wait_for(lambda n=retry: signer.persist_errors >= n, 5.0, "the writer stopped retrying")
            now_us += 1_000_000
            said += notices.check(now_us)
    assert [text for _, text in said] == [f"{NOT_SAVED}: {signer.reserve.last_error}"]
    assert notices.failing
