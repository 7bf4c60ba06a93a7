"""Import PX4 ULogs (pyulog) and ArduPilot DataFlash logs (pymavlink DFReader) into our .tlog.

Sensors become HIGHRES_IMU (IMU at its rate, the last magnetometer and barometer values carried
along, ``fields_updated`` marking which are fresh), GPS_RAW_INT and DISTANCE_SENSOR; the
autopilot's own estimate becomes reference LOCAL_POSITION_NED and ATTITUDE_QUATERNION. All come
from system 1, component 1 (the autopilot), so replay never snaps them to the ADIS16407's grid.
A missing sensor is a warning, not an error. Field names that changed across versions are handled:
ULog ``vehicle_gps_position``/``sensor_gps`` with ``lat`` (1e-7°) or ``latitude_deg``, ``alt`` (mm) or
``altitude_msl_m``; DataFlash IMU/XKF1 (or NKF1/EKF1), instance 0 or core 0 only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from mavnav.estimator.quaternion import quat_from_euler
from mavnav.logs.read_errors import log_reader
from mavnav.logs.same_file import refuse_overwriting_inputs
from mavnav.logs.tlog import TlogWriter

FRESH_IMU, FRESH_MAG, FRESH_BARO, FRESH_TEMP = 0x003F, 0x01C0, 0x0200, 0x1000


@dataclass
class ImportResult:
    counts: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)


class _Out:
    def __init__(self) -> None:
        self.mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
        self.items: list[tuple[int, bytes]] = []
        self.counts: dict[str, int] = {}

    def add(self, t_us: int, msg) -> None:
        self.items.append((int(t_us), msg.pack(self.mav)))
        kind = msg.get_type()
        self.counts[kind] = self.counts.get(kind, 0) + 1

    def write(self, path: Path) -> None:
        self.items.sort(key=lambda item: item[0])
        w = TlogWriter(path)
        for t, frame in self.items:
            w.write(t, frame)
        w.close()


def _imu_messages(out: _Out, t_imu, gyro, accel, t_mag, mag, t_baro, pressure_pa, temperature) -> None:
    """HIGHRES_IMU per IMU sample, the newest mag/baro value carried along and marked when fresh."""
    im = ib = -1
    last_mag, last_p = (0.0, 0.0, 0.0), 0.0
    for k, t in enumerate(t_imu):
        flags = FRESH_IMU
        while t_mag is not None and im + 1 < len(t_mag) and t_mag[im + 1] <= t:
            im += 1
            last_mag = tuple(float(v) for v in mag[im])
            flags |= FRESH_MAG
        while t_baro is not None and ib + 1 < len(t_baro) and t_baro[ib + 1] <= t:
            ib += 1
            last_p = float(pressure_pa[ib])
            flags |= FRESH_BARO | FRESH_TEMP
        temp = float(temperature[ib]) if temperature is not None and ib >= 0 else 25.0
        out.add(t, mavlink2.MAVLink_highres_imu_message(int(t), *(float(v) for v in accel[k]),
                                                        *(float(v) for v in gyro[k]), *last_mag, last_p / 100.0,
                                                        0.0, 0.0, temp, flags, 0))


def _gps_message(t, lat_deg, lon_deg, alt_msl_m, alt_ell_m, hdop, speed, course_deg, fix_type, sats):
    vel = 65535 if speed is None or not math.isfinite(speed) else min(65534, round(speed * 100))
    cog = 65535 if course_deg is None or not math.isfinite(course_deg) else round(course_deg * 100) % 36000
    return mavlink2.MAVLink_gps_raw_int_message(int(t), int(fix_type), round(lat_deg * 1e7), round(lon_deg * 1e7),
                                                round(alt_msl_m * 1000), min(65534, round(hdop * 100)), 65535, vel,
                                                cog, int(sats), round(alt_ell_m * 1000))


def _reference(out: _Out, t, pos, vel) -> None:
    out.add(t, mavlink2.MAVLink_local_position_ned_message(int(t) // 1000, *(float(v) for v in pos),
                                                           *(float(v) for v in vel)))


def _attitude(out: _Out, t, q, rates=(0.0, 0.0, 0.0)) -> None:
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q)
    out.add(t, mavlink2.MAVLink_attitude_quaternion_message(int(t) // 1000, *(float(v) for v in q),
                                                            *(float(r) for r in rates), [0.0, 0.0, 0.0, 0.0]))


# -- PX4 ULog ---------------------------------------------------------------------------------------
def _topic(ulog, *names):
    for name in names:
        for d in ulog.data_list:
            if d.name == name and d.multi_id == 0:
                return d.data
    return None


def _cols(data, stem, n=3):
    return np.column_stack([data[f"{stem}[{i}]"] for i in range(n)])


def import_ulog(src: Path, dst: Path) -> ImportResult:
    from pyulog import ULog

    try:
        ulog = ULog(str(src))
    except Exception as exc:   # pyulog raises many kinds on a broken file
        raise ValueError(f"{src}: not a readable ULog ({type(exc).__name__}: {exc})") from None
    result, out = ImportResult(), _Out()
    if getattr(ulog, "file_corruption", False):
        result.warnings.append(f"{src}: pyulog reports file corruption; imported what it could read")
    imu = _topic(ulog, "sensor_combined")
    mag = _topic(ulog, "vehicle_magnetometer", "sensor_mag")
    baro = _topic(ulog, "vehicle_air_data", "sensor_baro")
    if imu is None:
        result.warnings.append("no sensor_combined: no IMU")
    else:
        t_mag = mag["timestamp"] if mag is not None else None
        mag_v = _cols(mag, "magnetometer_ga") if mag is not None and "magnetometer_ga[0]" in mag else (
            np.column_stack([mag["x"], mag["y"], mag["z"]]) if mag is not None else None)
        if mag is None:
            result.warnings.append("no magnetometer")
        if baro is None:
            result.warnings.append("no barometer")
        p = None if baro is None else baro.get("baro_pressure_pa", baro.get("pressure"))
        temp = None if baro is None else baro.get("baro_temp_celcius", baro.get("temperature"))
        _imu_messages(out, imu["timestamp"], _cols(imu, "gyro_rad"), _cols(imu, "accelerometer_m_s2"), t_mag, mag_v,
                      None if baro is None else baro["timestamp"], p, temp)
    gps = _topic(ulog, "vehicle_gps_position", "sensor_gps")
    if gps is None:
        result.warnings.append("no GPS")
    else:
        for k, t in enumerate(gps["timestamp"]):
            lat = gps["latitude_deg"][k] if "latitude_deg" in gps else gps["lat"][k] / 1e7
            lon = gps["longitude_deg"][k] if "longitude_deg" in gps else gps["lon"][k] / 1e7
            alt = gps["altitude_msl_m"][k] if "altitude_msl_m" in gps else gps["alt"][k] / 1000
            ell = gps["altitude_ellipsoid_m"][k] if "altitude_ellipsoid_m" in gps else gps["alt_ellipsoid"][k] / 1000
            out.add(t, _gps_message(t, lat, lon, alt, ell, gps["hdop"][k], gps["vel_m_s"][k],
                                    math.degrees(gps["cog_rad"][k]), gps["fix_type"][k], gps["satellites_used"][k]))
    dist = _topic(ulog, "distance_sensor")
    if dist is not None:
        for k, t in enumerate(dist["timestamp"]):
            cm = round(float(dist["current_distance"][k]) * 100)
            lo, hi = round(float(dist["min_distance"][k]) * 100), round(float(dist["max_distance"][k]) * 100)
            out.add(t, mavlink2.MAVLink_distance_sensor_message(
                int(t) // 1000, lo, hi, cm, mavlink2.MAV_DISTANCE_SENSOR_LASER, 0, int(dist["orientation"][k]), 255,
                0.0, 0.0, [0.0, 0.0, 0.0, 0.0], int(dist["signal_quality"][k]) if "signal_quality" in dist else 0))
    lpos = _topic(ulog, "vehicle_local_position")
    att = _topic(ulog, "vehicle_attitude")
    if lpos is None or att is None:
        result.warnings.append("no vehicle_local_position/vehicle_attitude: no reference")
    else:
        for k, t in enumerate(lpos["timestamp"]):
            _reference(out, t, (lpos["x"][k], lpos["y"][k], lpos["z"][k]),
                       (lpos["vx"][k], lpos["vy"][k], lpos["vz"][k]))
        q = _cols(att, "q", 4)
        for k, t in enumerate(att["timestamp"]):
            rates = (att["rollspeed"][k], att["pitchspeed"][k], att["yawspeed"][k]) if "rollspeed" in att else (0, 0, 0)
            _attitude(out, t, q[k], rates)
    out.write(dst)
    result.counts = out.counts
    return result


# -- ArduPilot DataFlash -----------------------------------------------------------------------------
def import_dataflash(src: Path, dst: Path) -> ImportResult:
    from pymavlink import DFReader

    try:
        log = DFReader.DFReader_binary(str(src))
    except Exception as exc:
        raise ValueError(f"{src}: not a readable DataFlash log ({type(exc).__name__}: {exc})") from None
    result, out = ImportResult(), _Out()
    rows: dict[str, list] = {k: [] for k in ("IMU", "MAG", "BARO", "GPS", "RFND", "XKF1", "NKF1", "EKF1", "ATT")}
    while (m := log.recv_match(type=list(rows))) is not None:
        d = m.to_dict()
        if d.get("I", 0) != 0 or d.get("C", 0) != 0:
            continue            # first instance / first EKF core only
        rows[m.get_type()].append(d)
    imu = rows["IMU"]
    if not imu:
        result.warnings.append("no IMU")
    else:
        mag, baro = rows["MAG"], rows["BARO"]
        for name, r in (("magnetometer", mag), ("barometer", baro)):
            if not r:
                result.warnings.append(f"no {name}")
        _imu_messages(out, [r["TimeUS"] for r in imu], [(r["GyrX"], r["GyrY"], r["GyrZ"]) for r in imu],
                      [(r["AccX"], r["AccY"], r["AccZ"]) for r in imu],
                      [r["TimeUS"] for r in mag] or None,
                      [(r["MagX"] / 1000, r["MagY"] / 1000, r["MagZ"] / 1000) for r in mag],   # mGauss → gauss
                      [r["TimeUS"] for r in baro] or None, [r["Press"] for r in baro], [r["Temp"] for r in baro])
    if not rows["GPS"]:
        result.warnings.append("no GPS")
    for r in rows["GPS"]:
        if r.get("Status", 0) >= 3:
            out.add(r["TimeUS"], _gps_message(r["TimeUS"], r["Lat"], r["Lng"], r["Alt"], r["Alt"], r["HDop"],
                                              r["Spd"], r["GCrs"], 3, r["NSats"]))
    for r in rows["RFND"]:
        cm = round(r["Dist"] * 100)
        out.add(r["TimeUS"], mavlink2.MAVLink_distance_sensor_message(
            r["TimeUS"] // 1000, 20, 765, cm, mavlink2.MAV_DISTANCE_SENSOR_ULTRASOUND, 0, 25, 255, 0.0, 0.0,
            [0.0, 0.0, 0.0, 0.0], 100 if r.get("Stat", 4) == 4 else 1))
    ekf = rows["XKF1"] or rows["NKF1"] or rows["EKF1"]
    if not ekf:
        result.warnings.append("no XKF1/NKF1/EKF1: no reference")
    for r in ekf:
        _reference(out, r["TimeUS"], (r["PN"], r["PE"], r["PD"]), (r["VN"], r["VE"], r["VD"]))
        _attitude(out, r["TimeUS"], quat_from_euler(*(math.radians(r[k]) for k in ("Roll", "Pitch", "Yaw"))))
    out.write(dst)
    result.counts = out.counts
    return result


@log_reader("src")
def import_log(src: Path, dst: Path) -> ImportResult:
    refuse_overwriting_inputs(dst, src)              # before anything is opened for writing
    from mavnav.logs.nmea_import import import_nmea, looks_like_nmea  # it imports ImportResult from here

    if looks_like_nmea(src):
        return import_nmea(src, dst)
    head = src.read_bytes()[:16]
    if head.startswith(b"ULog"):
        return import_ulog(src, dst)
    if src.suffix.lower() in (".bin", ".log") or head[:2] == b"\xa3\x95":
        return import_dataflash(src, dst)
    raise ValueError(f"{src}: neither a PX4 ULog nor an ArduPilot DataFlash .bin nor an NMEA capture")
