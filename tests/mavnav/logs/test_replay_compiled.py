"""A record made with the compiled predict (estimator.compiled = on) replays bit-identically with it (issue 16).

Replayed with the numpy predict the filter differs by rounding (~1e-16 relative per step); on this
6 s hover the float32 outputs happened to come out byte-identical too, but that is not promised, so
only agreement to 1e-5 m is asserted for the other path."""

from dataclasses import replace

import numpy as np
import pytest

from mavnav.bridge.app import build_ekf
from mavnav.config import load_config
from mavnav.estimator.predict_compiled import numba_missing_reason
from mavnav.logs.replay import replay
from mavnav.logs.tlog import read_tlog
from tests.mavnav.bridge.harness import config_copy
from tests.mavnav.logs.test_replay import payloads, record_hover

pytestmark = pytest.mark.skipif(bool(numba_missing_reason()), reason=numba_missing_reason() or "numba present")


def with_compiled(config, mode: str):
    return replace(config, estimator=replace(config.estimator, compiled=mode))


def positions(path) -> np.ndarray:
    return np.array([(m.x, m.y, m.z) for _, m in read_tlog(path)
                     if m.get_type() == "ODOMETRY" and m.get_srcComponent() == 191])


def test_a_compiled_record_replays_bit_identically_with_the_compiled_path(tmp_path):
    config = with_compiled(load_config(config_copy(tmp_path)), "on")
    assert type(build_ekf(config)._propagator).__name__ == "CompiledPropagator"   # the setting reaches the filter
    live = tmp_path / "live.tlog"
    record_hover(config, live, 6.0)
    same, other = tmp_path / "same.tlog", tmp_path / "numpy.tlog"
    replay(config, live, same)
    replay(with_compiled(config, "off"), live, other)
    for kind in ("ODOMETRY", "ATTITUDE_QUATERNION"):
        a, b = payloads(live, kind), payloads(same, kind)
        assert len(a) > 50 and a == b, kind
    a, b = positions(live), positions(other)
    assert a.shape == b.shape and len(a) > 50
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-5)     # float32 outputs: the paths differ by ~1e-15
