"""ImuFrontEnd.add_block against add, sample by sample: the same DeltaImu bit for bit, at the same
samples, and the same partial sums left for what follows (blocks and single samples mixed)."""

import numpy as np
import pytest

from mavnav.estimator.imu_frontend import ImuFrontEnd

FS = 819.2


def stream(n, seed, jitter_us=1):
    """A moving IMU at 819.2 Hz with µs stamps (so dt varies by a µs, as a record's does)."""
    rng = np.random.default_rng(seed)
    t_us = 10_000_000 + np.round(np.arange(1, n + 1) * 1e6 / FS).astype(np.int64)
    t_us += rng.integers(-jitter_us, jitter_us + 1, n)
    dt = np.diff(np.concatenate(([t_us[0] - 1221], t_us))) / 1e6
    t = np.arange(n) / FS
    gyro = np.stack([0.8 * np.sin(7 * t), 0.5 * np.cos(11 * t), 0.3 * np.sin(3 * t)], axis=1)
    gyro += rng.normal(0, 0.02, (n, 3))
    accel = np.stack([2 * np.cos(5 * t), np.sin(9 * t), -9.81 + 0.5 * np.sin(2 * t)], axis=1)
    accel += rng.normal(0, 0.1, (n, 3))
    return t_us, gyro, accel, dt


def per_sample(front, t_us, gyro, accel, dt):
    out = []
    for k in range(len(dt)):
        d = front.add(int(t_us[k]), tuple(gyro[k].tolist()), tuple(accel[k].tolist()), float(dt[k]))
        if d is not None:
            out.append((k, d))
    return out


def state(front):
    return (front._alpha, front._beta, front._upsilon, front._scul, front._dth_prev, front._dv_prev,
            front._dt, front._n, front._seen, front._fast, front._seen_s, front._prev_sample)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_blocks_give_the_per_sample_deltas_bit_for_bit(seed):
    t_us, gyro, accel, dt = stream(3000, seed)
    reference = ImuFrontEnd()
    expected = per_sample(reference, t_us, gyro, accel, dt)
    front = ImuFrontEnd()
    got = []
    rng = np.random.default_rng(seed + 100)
    cuts = np.sort(rng.choice(np.arange(1, 3000), 40, replace=False)).tolist()
    bounds = list(zip([0] + cuts, cuts + [3000], strict=True))
    for i, (a, b) in enumerate(bounds):
        if i % 5 == 4:         # now and then single samples between blocks
            got += [(a + k, d) for k, d in per_sample(front, t_us[a:b], gyro[a:b], accel[a:b], dt[a:b])]
            continue
        result = front.add_block(t_us[a:b], gyro[a:b], accel[a:b], dt[a:b])
        assert result is not None
        got += [(a + k, d) for k, d in zip(*result, strict=True)]
    assert len(expected) > 700
    assert [k for k, _ in got] == [k for k, _ in expected]
    for (_, d), (_, e) in zip(got, expected, strict=True):
        assert d == e              # the dataclass's ==: every float equal, no tolerance
        assert [x.hex() for x in d.gyro_rad_s + d.accel_m_s2] == [x.hex() for x in e.gyro_rad_s + e.accel_m_s2]
    assert state(front) == state(reference)


def test_a_block_ending_on_an_interval_end_leaves_nothing_partial():
    t_us, gyro, accel, dt = stream(400, 4, jitter_us=0)
    reference = ImuFrontEnd()
    expected = per_sample(reference, t_us, gyro, accel, dt)
    end = expected[10][0] + 1
    front = ImuFrontEnd()
    indices, deltas = front.add_block(t_us[:end], gyro[:end], accel[:end], dt[:end])
    assert indices[-1] == end - 1 and front._n == 0
    indices2, deltas2 = front.add_block(t_us[end:], gyro[end:], accel[end:], dt[end:])
    assert deltas + deltas2 == [d for _, d in expected]


def test_refused_with_nothing_changed_for_a_slow_sample_or_a_warning():
    t_us, gyro, accel, dt = stream(300, 5)
    front = ImuFrontEnd()
    front.add_block(t_us[:10], gyro[:10], accel[:10], dt[:10])
    before = state(front)
    slow = dt.copy()
    slow[20] = 0.004           # ≥ half the filter period: add's low-rate path
    assert front.add_block(t_us[10:], gyro[10:], accel[10:], slow[10:]) is None
    assert state(front) == before
    fast = gyro * 500.0         # every sample rotates past the limit: the warning falls due at 200
    assert front.add_block(t_us[10:], fast[10:], accel[10:], dt[10:]) is None
    assert state(front) == before and front.warning is None
