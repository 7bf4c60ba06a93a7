"""The most important bridge test: real autopilot traffic (ArduCopter 4.7, PX4 1.16) through the bridge.

Each companion-link capture goes into the bridge's autopilot link and the matching GCS-link
capture into its GCS link, at their own pace. The bridge must survive, forward each frame by the
MAVLink routing rules (byte for byte), keep ODOMETRY at its rate and answer the ground station's
requests that the autopilot routed to 1/191.
"""

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from mavnav.estimator.params import param_schema
from tests.mavnav.bridge.capture_replay import AUTOPILOTS, replay, targets

COUNT = len(param_schema()) + 2
OURS = (1, 191)


def source(raw: bytes) -> tuple[int, int]:
    return raw[5], raw[6]          # MAVLink 2 header: sysid, compid


def expected_forwarding(ap_frames, gcs_frames) -> tuple[list[bytes], list[bytes]]:
    """What a MAVLink router must pass on, in order: (to the GCS end, to the autopilot end).

    Written from the routing guide, apart from the bridge's code: a frame from our own ids is a
    loop (dropped); a broadcast (no target, or system 0) goes to the other link; a targeted one
    only if its target (component 0: any component of that system) was heard on the other link.
    """
    heard = {"ap": set(), "gcs": set()}
    out = {"ap": [], "gcs": []}
    merged = sorted([(t, 0, "ap", raw, m) for t, raw, m in ap_frames]
                    + [(t, 1, "gcs", raw, m) for t, raw, m in gcs_frames], key=lambda row: row[:2])
    for _, _, link, raw, msg in merged:
        other = "gcs" if link == "ap" else "ap"
        if source(raw) == OURS:
            continue
        if source(raw)[1] != 0:
            heard[link].add(source(raw))
        target = targets(msg)
        if target is None or target[0] == 0:
            out[other].append(raw)
        elif target != OURS and any(s == target[0] and target[1] in (0, c) for s, c in heard[other]):
            out[other].append(raw)
    return out["gcs"], out["ap"]


@pytest.fixture(scope="module", params=AUTOPILOTS)
def replayed(request, tmp_path_factory):
    from tests.conftest import SHARED_DATA
    if not SHARED_DATA.is_dir():
        pytest.skip("../shared/data is absent")
    return (request.param, *replay(tmp_path_factory.mktemp(request.param), SHARED_DATA, request.param))


def test_every_frame_is_forwarded_by_the_routing_rules_byte_for_byte_in_order(replayed):
    _, bridge, ap, gcs, _ = replayed
    to_gcs, to_ap = expected_forwarding(ap.frames, gcs.frames)
    assert [raw for raw in gcs.raw_in if source(raw) != OURS] == to_gcs
    assert [raw for raw in ap.raw_in if source(raw) != OURS] == to_ap
    # the GCS end's COMMAND_ACK for 255/190 went to the autopilot link, where the GCS was heard
    assert any(raw[7] == mavlink2.MAVLINK_MSG_ID_COMMAND_ACK for raw in to_ap)


def test_frames_for_us_or_from_our_own_ids_are_not_forwarded(replayed):
    _, bridge, ap, gcs, _ = replayed
    for_us = [raw for _, raw, m in ap.frames if targets(m) == OURS]
    assert len(for_us) == 3 and not set(for_us) & set(gcs.raw_in)
    echoes = [raw for _, raw, _ in gcs.frames if source(raw) == OURS]          # our HEARTBEAT, looped back
    assert echoes and len(ap.of("HEARTBEAT", 191)) == bridge.stats.sent["HEARTBEAT"]   # ours only
    assert bridge.stats.loops == len(echoes)
    assert bridge.stats.handler_errors == 0


def test_routed_requests_to_1_191_are_answered(replayed):
    name, bridge, ap, _, _ = replayed
    values = ap.of("PARAM_VALUE", 191)
    by_index = {i: sum(v.param_index == i for v in values) for i in range(COUNT)}
    # two list requests (to 1/0 and to 1/191) and one read of EKF_GPS_XY_SIG (index 0)
    assert min(by_index.values()) >= 2 and by_index[0] >= 3, by_index
    assert {v.param_count for v in values} == {COUNT}
    acks = ap.of("COMMAND_ACK", 191)
    assert [(a.command, a.result, a.target_system, a.target_component) for a in acks] == [
        (mavlink2.MAV_CMD_REQUEST_MESSAGE, mavlink2.MAV_RESULT_ACCEPTED, 255, 190)]
    assert len(ap.of("AUTOPILOT_VERSION", 191)) == 1
    # neither captured autopilot was fusing anything from 1/191, and the bridge reads that from them
    # (ArduPilot: "PreArm: VisOdom: not healthy"; PX4: ESTIMATOR_STATUS flags 165, no POS_HORIZ_REL)
    assert bridge.autopilot.fused is False and bridge.autopilot.sessions == 1


def test_odometry_keeps_its_rate(replayed):
    _, bridge, ap, _, seconds = replayed
    odom = ap.of("ODOMETRY", 191)
    stamps = [m.time_usec for m in odom]
    gaps = [(b - a) / 1e6 for a, b in zip(stamps, stamps[1:], strict=False)]
    assert max(gaps) < 0.05
    assert (len(odom) - 1) / ((stamps[-1] - stamps[0]) / 1e6) == pytest.approx(30.0, rel=0.03)
    assert (stamps[-1] - stamps[0]) / 1e6 > seconds - 5


@pytest.mark.parametrize("autopilot", AUTOPILOTS[:1])
def test_without_a_gcs_heard_nothing_targeted_goes_to_the_gcs_link(tmp_path, shared_data, autopilot):
    """Only the companion capture: the GCS link has heard nobody, so the GCS's PARAM_REQUEST_LIST
    to 1/0 (routed to us by the autopilot) must not be echoed onto it; broadcasts still are."""
    bridge, ap, gcs, _ = replay(tmp_path, shared_data, autopilot, gcs_capture=False, until_s=25.0)
    to_gcs, _ = expected_forwarding(ap.frames, [])
    assert [raw for raw in gcs.raw_in if source(raw) != OURS] == to_gcs
    assert any(targets(m) == (1, 0) for _, _, m in ap.frames)
