"""Bulk HIGHRES_IMU decode (mavnav/logs/imu_records.py) against pymavlink's own decode."""

import math

from pymavlink.dialects.v20 import common as mavlink2

from mavnav.logs.imu_records import HIGHRES_IMU_DTYPE, PAYLOAD_BYTES, imu_samples


def _message(k: int):
    return mavlink2.MAVLink_highres_imu_message(
        1000 * k + 7, 0.1 * k, -0.2, -9.8 + 0.01 * k, 0.01 * k, -0.02, 0.03, 0.2, 0.01, 0.4,
        1013.25 - 0.01 * k, 0.0, 12.0, 25.5 + 0.1 * k, 0x1FFF, 0)


def test_the_dtype_is_the_wire_layout():
    assert HIGHRES_IMU_DTYPE.itemsize == PAYLOAD_BYTES == 63


def test_a_foreign_record_decodes_to_pymavlink_values():
    mav = mavlink2.MAVLink(None)
    messages = [_message(k) for k in range(5)]
    payloads = []
    for msg in messages:
        frame = msg.pack(mav)
        payloads.append(frame[10:10 + frame[1]].ljust(PAYLOAD_BYTES, b"\0"))
    parsed = [mav.decode(bytearray(m.pack(mav))) for m in messages]
    samples = imu_samples(payloads, [False] * 5)
    for sample, msg in zip(samples, parsed, strict=True):
        assert sample.t_us == msg.time_usec
        assert sample.gyro_rad_s == (msg.xgyro, msg.ygyro, msg.zgyro)
        assert sample.accel_m_s2 == (msg.xacc, msg.yacc, msg.zacc)
        assert sample.mag_gauss == (msg.xmag, msg.ymag, msg.zmag)
        assert sample.pressure_pa == msg.abs_pressure * 100.0
        assert sample.temperature_c == msg.temperature
        assert not sample.saturated
        assert all(isinstance(v, float) and math.isfinite(v) for v in sample.gyro_rad_s)
