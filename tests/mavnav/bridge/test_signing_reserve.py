"""The signing timestamp's reserved window is renewed off the signing path: the thread that signs
frames (the loop) never waits for an fsync, and the file still always runs ahead of what was sent."""

import os
import threading

from mavnav.bridge.signing import PERSIST_AHEAD, SIGNING_EPOCH_US, Signer, read_timestamp

NOW_US = SIGNING_EPOCH_US + 11 * 365 * 86_400 * 10**6


def test_signing_never_fsyncs_on_its_own_thread_and_the_window_stays_ahead(tmp_path, monkeypatch):
    state = tmp_path / "signing-timestamp"
    wall = [NOW_US]
    signer = Signer(os.urandom(32), lambda: wall[0], state)      # the first reservation: inline, at start
    fsyncs = []
    real_fsync = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (fsyncs.append(threading.get_ident()), real_fsync(fd))[1])
    here = threading.get_ident()
    sent = []
    for k in range(4000):                                 # 4 min of timestamps: several renewals
        wall[0] = NOW_US + k * 60_000
        sent.append(signer.next_timestamp())
        if k % 500 == 0:
            assert signer.reserve.wait(5.0)               # give the writer its time (30 s of stamps in flight)
    assert signer.reserve.wait(5.0)
    assert fsyncs and here not in fsyncs                  # renewed, and never on the signing thread
    assert read_timestamp(state) > max(sent)
    assert read_timestamp(state) <= max(sent) + PERSIST_AHEAD
    assert signer.beyond_reserve == 0
