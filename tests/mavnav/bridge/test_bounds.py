"""Bounds: a flood of refused PARAM_SETs neither grows memory nor pushes safety texts out."""

from pymavlink.dialects.v20 import common as mavlink2

from mavnav.bridge.text_queue import TextQueue
from tests.mavnav.bridge.harness import drive, gcs_bridge

REAL32 = mavlink2.MAV_PARAM_TYPE_REAL32


def test_a_refusal_flood_never_pushes_imu_lost_out_and_memory_stays_bounded(tmp_path):
    with gcs_bridge(tmp_path) as (gcs, link, clock, bridge):
        drive(bridge, clock, 3.0, peers=[gcs])                  # "EKF started" and the like go out first
        gcs.drain(0.1)
        gcs.received.clear()
        bridge.notify(mavlink2.MAV_SEVERITY_CRITICAL, "IMU lost")
        mav = gcs.mav
        for k in range(3000):                                    # each one a new text
            frame = mav.param_set_encode(1, 191, b"EKF_SONAR_SIG", 1000.0 + k, REAL32).pack(mav)
            bridge.on_link_data(link, frame)
        bridge.notify(mavlink2.MAV_SEVERITY_WARNING, "EKF: gps rejected by gate")
        assert bridge.params.refused == 3000
        assert bridge.texts.memory_size() <= 256 and len(bridge.texts) <= 16 + 4
        gcs.drain(0.2)                                           # the 3000 PARAM_VALUE answers
        gcs.received.clear()
        drive(bridge, clock, 3.0, peers=[gcs])
        gcs.drain(0.2)
        texts = [m.text for m in gcs.of("STATUSTEXT")]
        assert texts[0].endswith("IMU lost") and texts[1].endswith("EKF: gps rejected by gate")
        assert any("rejected EKF_SONAR_SIG" in t for t in texts[2:])   # chatter still gets through after


def test_text_queue_evicts_the_least_severe_and_forgets_old_texts():
    q = TextQueue(repeat_us=5_000_000, safety_slots=3, chatter_slots=1, memory=10)
    for k, severity in enumerate((4, 4, 2, 4, 6, 1)):
        q.push(severity, f"t{k}", now_us=k)
    assert [q.pop() for _ in range(3)] == [(1, "t5"), (2, "t2"), (4, "t0")] and q.pop() is None
    q.push(4, "same", now_us=100)
    q.push(4, "same", now_us=200)                              # a repeat within 5 s: dropped
    assert q.stats.repeats == 1
    for k in range(1000):
        q.push(4, f"flood {k}", now_us=10_000_000 + k, chatter=True)
    assert q.memory_size() <= 10 and q.stats.dropped_chatter == 999


def test_with_a_dead_imu_pending_fixes_and_ranges_stay_bounded(tmp_path):
    from mavnav.drivers.samples import RangeSample
    from tests.mavnav.bridge.harness import fix_at
    with gcs_bridge(tmp_path) as (gcs, link, clock, bridge):
        for k in range(36_000):                                   # an hour of GPS and sonar, no IMU at all
            t = 10_000_000 + k * 100_000
            clock.set_us(t)
            bridge.on_gps(fix_at(t))
            bridge.on_range(RangeSample(t, 0.7 + 0.001 * (k % 2), True, 70))
        assert len(bridge.pipeline._gps) <= 64 and len(bridge.pipeline._sonar) <= 64
