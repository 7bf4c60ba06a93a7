"""Routing by the MAVLink rules, between a pymavlink autopilot (1/1) and a pymavlink GCS (255/190)."""

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from tests.mavnav.bridge.harness import joined_texts, settle, two_links

REAL32 = mavlink2.MAV_PARAM_TYPE_REAL32


def test_param_value_and_param_ext_from_either_link_never_reach_the_parameter_server(tmp_path):
    with two_links(tmp_path) as (autopilot, gcs, clock, bridge):
        for peer in (autopilot, gcs):
            peer.mav.param_value_send(b"STAT_RUNTIME", 1390.0, mavlink2.MAV_PARAM_TYPE_UINT32, 1379, 65535)
            peer.mav.param_ext_value_send(b"CAM_MODE", b"\x01", 1, 10, mavlink2.MAV_PARAM_EXT_TYPE_UINT8)
            peer.mav.param_ext_ack_send(b"CAM_MODE", b"\x01", mavlink2.MAV_PARAM_EXT_TYPE_UINT8, 0)
        settle(bridge, clock, [autopilot, gcs])
        assert bridge.stats.handler_errors == 0
        assert not [t for t in joined_texts(autopilot.of("STATUSTEXT")) if "failed" in t]
        # forwarded to the other side, never answered by us
        assert [m.param_id for m in gcs.of("PARAM_VALUE") if m.get_srcComponent() == 1] == ["STAT_RUNTIME"]
        assert [m.param_id for m in autopilot.of("PARAM_VALUE") if m.get_srcComponent() == 190] == ["STAT_RUNTIME"]
        assert len(gcs.of("PARAM_EXT_ACK")) == 1 and len(autopilot.of("PARAM_EXT_VALUE")) == 1
        assert not [m for m in gcs.of("PARAM_VALUE") if m.get_srcComponent() == 191]


def test_bad_addresses_are_routed_or_dropped_by_the_rules_and_counted(tmp_path):
    with two_links(tmp_path) as (autopilot, gcs, clock, bridge):
        loops, unroutable, unknown = bridge.stats.loops, bridge.routes.unroutable, bridge.stats.unknown
        # a command for the autopilot: forwarded to it, not acked by us
        gcs.mav.command_long_send(1, 1, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        # a target nobody has heard of: dropped
        gcs.mav.param_request_read_send(7, 1, b"X", -1)
        # a frame carrying our own ids (a loop between two routers)
        gcs.conn.mav.srcComponent = 191
        gcs.conn.mav.srcSystem = 1
        gcs.mav.heartbeat_send(mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 4)
        gcs.conn.mav.srcSystem, gcs.conn.mav.srcComponent = 255, 190
        # a message id outside the common dialect (PX4's id 380), straight off the capture's shape
        frame = bytearray(b"\xfd\x04\x00\x00\x07\x01\x01" + (380).to_bytes(3, "little") + b"\x01\x02\x03\x04\x00\x00")
        gcs.conn.write(bytes(frame))
        settle(bridge, clock, [autopilot, gcs])
        assert [m.command for m in autopilot.of("COMMAND_LONG")] == [mavlink2.MAV_CMD_COMPONENT_ARM_DISARM]
        assert not gcs.of("COMMAND_ACK")
        assert not autopilot.of("PARAM_REQUEST_READ") and bridge.routes.unroutable == unroutable + 1
        assert bridge.stats.loops == loops + 1
        assert any(t.startswith("frames with our ids 1/191 arrive on udpout:127.0.0.1:")
                   for t in joined_texts(autopilot.of("STATUSTEXT")))
        assert bridge.stats.unknown == unknown + 1
        assert any(bytes(m.get_msgbuf())[7:10] == (380).to_bytes(3, "little") for m in autopilot.received)
        assert bridge.stats.handler_errors == 0


def test_a_handler_that_raises_is_caught_counted_and_reported_once(tmp_path):
    with two_links(tmp_path) as (autopilot, gcs, clock, bridge):
        def broken(msg, link, now_us):
            raise KeyError("boom")
        bridge._handlers["TIMESYNC"] = (broken, False)     # the table's entry, not the bridge, is replaced
        for k in range(3):
            autopilot.mav.timesync_send(0, 1000 + k)
        settle(bridge, clock, [autopilot, gcs], 1.5)
        assert bridge.stats.handler_errors == 3
        texts = joined_texts(gcs.of("STATUSTEXT"))
        assert texts.count("TIMESYNC handler failed: KeyError: 'boom'") == 1, texts
        assert gcs.of("ODOMETRY")                      # still running


def test_param_set_is_answered_on_every_link(tmp_path):
    with two_links(tmp_path) as (autopilot, gcs, clock, bridge):
        gcs.mav.param_set_send(1, 191, b"EKF_MAG_SIG", 0.3, REAL32)
        settle(bridge, clock, [autopilot, gcs])
        for peer in (autopilot, gcs):      # a second GCS behind the autopilot sees the change too
            values = [m for m in peer.of("PARAM_VALUE") if m.get_srcComponent() == 191]
            assert [(v.param_id, v.param_value) for v in values] == [("EKF_MAG_SIG", pytest.approx(0.3))]


def test_a_broadcast_to_every_system_is_ours_to_process_too(tmp_path):
    """target 0/0 (a script that has not heard a heartbeat yet): the routing guide's "components are
    expected to process ... broadcast messages": our list and our version come back, the autopilot
    gets the request forwarded, and a command we do not support is still left to the autopilot."""
    with two_links(tmp_path) as (autopilot, gcs, clock, bridge):
        gcs.mav.param_request_list_send(0, 0)
        gcs.mav.command_long_send(0, 0, mavlink2.MAV_CMD_REQUEST_MESSAGE, 0,
                                  mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
        gcs.mav.command_long_send(0, 0, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        settle(bridge, clock, [autopilot, gcs], 1.0)
        ours = [m for m in gcs.received if m.get_srcComponent() == 191]
        assert len([m for m in ours if m.get_type() == "PARAM_VALUE"]) == len(bridge.params.specs)
        assert [(m.command, m.result) for m in ours if m.get_type() == "COMMAND_ACK"] == [
            (mavlink2.MAV_CMD_REQUEST_MESSAGE, mavlink2.MAV_RESULT_ACCEPTED)]
        assert [m.get_type() for m in ours if m.get_type() == "AUTOPILOT_VERSION"] == ["AUTOPILOT_VERSION"]
        assert len(autopilot.of("PARAM_REQUEST_LIST")) == 1 and len(autopilot.of("COMMAND_LONG")) == 2


def test_a_huge_error_text_is_cut_short_not_fatal(tmp_path):
    """A handler's exception can carry any text (a numpy repr, a peer's bytes): more than 255
    chunks do not fit chunk_seq (uint8), and hundreds of chunks would flood a radio."""
    with two_links(tmp_path) as (autopilot, gcs, clock, bridge):
        def broken(msg, link, now_us):
            raise ValueError("x" * 20_000)
        bridge._handlers["TIMESYNC"] = (broken, False)
        autopilot.mav.timesync_send(0, 1000)
        settle(bridge, clock, [autopilot, gcs], 1.0)
        chunks = [m for m in gcs.of("STATUSTEXT") if m.id != 0]
        assert 1 < len(chunks) <= 5, len(chunks)
        text = joined_texts(gcs.of("STATUSTEXT"))
        assert any(t.startswith("TIMESYNC handler failed: ValueError: xxx") and t.endswith("...") for t in text)
        assert gcs.of("ODOMETRY")
