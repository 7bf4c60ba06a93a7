"""The fake autopilot's outgoing messages: plausible contents for a vehicle at rest on the ground.

Every message starts from all-zero fields (``zero_message``) and gets the few values a ground
station or the bridge would look at: the profile's HEARTBEAT, its estimator report (fused or
not), a level attitude, a home once one is set. Frames outside every pymavlink dialect (PX4's
ids 8, 380, 410, 411) are sent as raw MAVLink 2 frames with a zero CRC extra: their definitions
are not available, and no receiver can check them either (it forwards them, as the bridge does).
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as apm
from pymavlink.generator.mavcrc import x25crc

GRAVITY_M_S2 = 9.80665


def zero_message(kind: str):
    cls = getattr(apm, f"MAVLink_{kind.lower()}_message")
    args = []
    for name, ftype in zip(cls.fieldnames, cls.fieldtypes, strict=True):
        length = cls.array_lengths[cls.ordered_fieldnames.index(name)]
        args.append(b"" if ftype == "char" else [0] * length if length else 0)
    return cls(*args)


def stream_message(kind: str, now_us: int, fake):
    """One message of a stream, from the fake autopilot ``fake`` (its profile, state and clock)."""
    p = fake.profile
    msg = zero_message(kind)
    boot_ms = (now_us - fake.boot_us) // 1000
    if "time_boot_ms" in msg.fieldnames:
        msg.time_boot_ms = boot_ms & 0xFFFFFFFF
    if "time_usec" in msg.fieldnames:
        msg.time_usec = now_us - fake.boot_us
    if kind == "HEARTBEAT":
        msg.type, msg.autopilot = apm.MAV_TYPE_QUADROTOR, p.autopilot
        msg.base_mode, msg.custom_mode, msg.system_status, msg.mavlink_version = (p.base_mode, p.custom_mode,
                                                                                   p.system_status, 3)
    elif kind == "ESTIMATOR_STATUS":
        msg.flags = fake.ekf_flags()
        msg.pos_horiz_accuracy = 0.1 if fake.fused else 0.0
        msg.pos_vert_accuracy = 0.4
    elif kind == "EKF_STATUS_REPORT":
        msg.flags = fake.ekf_flags()
        msg.velocity_variance = msg.pos_horiz_variance = 0.01 if fake.fused else 0.0
    elif kind == "ATTITUDE_QUATERNION":
        msg.q1 = 1.0
    elif kind == "ATTITUDE_TARGET":
        msg.q = [1.0, 0.0, 0.0, 0.0]
    elif kind == "ODOMETRY":
        msg.frame_id, msg.child_frame_id = apm.MAV_FRAME_LOCAL_NED, apm.MAV_FRAME_BODY_FRD
        msg.q = [1.0, 0.0, 0.0, 0.0]
        msg.estimator_type = apm.MAV_ESTIMATOR_TYPE_GPS_INS
    elif kind == "HIGHRES_IMU":
        msg.zacc = -GRAVITY_M_S2
        msg.abs_pressure, msg.temperature, msg.fields_updated = 1013.25, 25.0, 0x1FFF
    elif kind == "SYS_STATUS":
        msg.voltage_battery, msg.current_battery, msg.battery_remaining = 16200, -1, 100
    elif kind == "SCALED_PRESSURE":
        msg.press_abs, msg.temperature = 1013.25, 2500
    elif kind == "BATTERY_STATUS":
        msg.voltages = [4050] * 4 + [65535] * 6
        msg.current_battery, msg.battery_remaining = -1, 100
    elif kind == "HOME_POSITION":
        lat, lon, alt = fake.home_at or fake.origin or (0, 0, 0)
        msg.latitude, msg.longitude, msg.altitude = lat, lon, alt
        msg.q = [1.0, 0.0, 0.0, 0.0]
    elif kind == "EXTENDED_SYS_STATE":
        msg.landed_state = apm.MAV_LANDED_STATE_ON_GROUND
    elif kind == "SYSTEM_TIME":
        msg.time_boot_ms = boot_ms & 0xFFFFFFFF
    return msg


CRC_EXTRA = {436: 193}         # CURRENT_MODE is in pymavlink's "all" dialect; the others are in none


def raw_frame(msg_id: int, mav, payload: bytes = b"\x00") -> bytes:
    """A MAVLink 2 frame for an id outside the common dialect (CRC extra 0 where none is known)."""
    header = bytes([0xFD, len(payload), 0, 0, mav.seq, mav.srcSystem, mav.srcComponent,
                    msg_id & 0xFF, (msg_id >> 8) & 0xFF, (msg_id >> 16) & 0xFF])
    mav.seq = (mav.seq + 1) % 256
    crc = x25crc(header[1:] + payload)
    crc.accumulate(bytes([CRC_EXTRA.get(msg_id, 0)]))
    return header + payload + crc.crc.to_bytes(2, "little")
