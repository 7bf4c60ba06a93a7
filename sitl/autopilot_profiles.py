"""What a real ArduCopter 4.7 and PX4 1.16 do on their companion link, as data for the fake autopilot.

Taken from the captures in ``../shared/data/autopilot/`` (``tests/sitl/test_autopilot_profiles.py``
compares the fake's streams with them when they are there) and from the facts measured against
the real SITL builds (its README):

- ArduCopter on SERIAL1 at default stream rates: HEARTBEAT 1 Hz (quad, ARDUPILOTMEGA), a TIMESYNC
  request every 10 s, PARAM_VALUE STAT_RUNTIME about every 30 s (on every link), "PreArm:" texts
  every 30 s while it cannot arm, GPS_GLOBAL_ORIGIN and HOME_POSITION once when set. It fuses
  ODOMETRY only in frame LOCAL_FRD (20) / child BODY_FRD (12), ignores messages less than 20 ms
  apart (above 50 Hz), calls vision unhealthy 300 ms after the last one, never fuses quality −1,
  and says "EKF3 IMU0 is using external nav data" within 20 ms of the first good one. Its
  EKF_STATUS_REPORT (ardupilotmega dialect) is sent at 1 Hz here, as with SR1_EXTRA3 = 1 (the
  capture, at default rates, has none).
- PX4 on its onboard link (mode Onboard): the streams below at the capture's rates (≈ 400
  messages/s, some outside the common dialect: ids 8, 380, 410, 411, 436), TIMESYNC requests at
  10 Hz, ESTIMATOR_STATUS at 1 Hz. It fuses ODOMETRY in frame LOCAL_NED (1) or LOCAL_FRD (20) with
  estimator_type VISION or VIO (it refuses GPS/GPS_INS: "ODOMETRY: estimator_type 5 unsupported"),
  quality ≥ EKF2_EV_QMIN and EKF2_EV_CTRL's horizontal-position bit, and its ESTIMATOR_STATUS gains
  POS_HORIZ_REL about 2 s after the first good message.

Parameter values are the README recipes' (so our default output is fused); a GCS can change them
through the bridge and the fake's fusion follows.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as apm

INT8, UINT8, INT16 = apm.MAV_PARAM_TYPE_INT8, apm.MAV_PARAM_TYPE_UINT8, apm.MAV_PARAM_TYPE_INT16
INT32, UINT32, REAL32 = apm.MAV_PARAM_TYPE_INT32, apm.MAV_PARAM_TYPE_UINT32, apm.MAV_PARAM_TYPE_REAL32
EST_NOT_FUSED = (apm.ESTIMATOR_ATTITUDE | apm.ESTIMATOR_VELOCITY_VERT | apm.ESTIMATOR_POS_VERT_ABS
                 | apm.ESTIMATOR_CONST_POS_MODE)                                    # 165, PX4's capture
EST_FUSED = (apm.ESTIMATOR_ATTITUDE | apm.ESTIMATOR_VELOCITY_HORIZ | apm.ESTIMATOR_VELOCITY_VERT
             | apm.ESTIMATOR_POS_HORIZ_REL | apm.ESTIMATOR_POS_VERT_ABS | apm.ESTIMATOR_PRED_POS_HORIZ_REL)
EKF_NOT_FUSED = apm.EKF_ATTITUDE | apm.EKF_VELOCITY_VERT | apm.EKF_POS_VERT_ABS | apm.EKF_CONST_POS_MODE
EKF_FUSED = (apm.EKF_ATTITUDE | apm.EKF_VELOCITY_HORIZ | apm.EKF_VELOCITY_VERT | apm.EKF_POS_HORIZ_REL
             | apm.EKF_POS_VERT_ABS | apm.EKF_PRED_POS_HORIZ_REL)


@dataclass(frozen=True)
class Profile:
    name: str
    autopilot: int                              # HEARTBEAT.autopilot
    base_mode: int
    custom_mode: int
    system_status: int
    params: dict                                # name → (value, MAV_PARAM_TYPE)
    streams: dict                               # message kind → rate Hz (built by the fake)
    timesync_period_us: int
    accepted_frames: frozenset
    accepted_estimators: frozenset
    fuse_after_us: int                          # from the first good ODOMETRY to "fused"
    vision_timeout_us: int
    min_interval_us: int                        # ODOMETRY closer than this is ignored
    boot_texts: tuple = ()
    fused_texts: tuple = ()
    not_fused_text: str = ""
    param_bytewise: bool = False                # PX4 sends INT32 values bit-cast into the float
    raw_streams: dict = field(default_factory=dict)   # message id → rate Hz, outside the common dialect
    capabilities: int = 0
    flight_sw_version: int = 0

    def fuses_config(self, params: dict) -> bool:
        """Whether the parameters let it fuse external navigation at all."""
        if self.name == "ardupilot":
            return params["VISO_TYPE"][0] >= 1 and params["EK3_SRC1_POSXY"][0] == 6
        return bool(int(params["EKF2_EV_CTRL"][0]) & 1)

    def quality_ok(self, quality: int, params: dict) -> bool:
        if self.name == "ardupilot":
            return quality >= 0
        return quality >= params["EKF2_EV_QMIN"][0]


ARDUPILOT = Profile(
    name="ardupilot", autopilot=apm.MAV_AUTOPILOT_ARDUPILOTMEGA, base_mode=81, custom_mode=0,
    system_status=apm.MAV_STATE_STANDBY,
    params={"FORMAT_VERSION": (120, INT16), "SYSID_THISMAV": (1, UINT8), "SERIAL1_PROTOCOL": (2, INT8),
            "SERIAL1_BAUD": (921, INT32), "VISO_TYPE": (1, INT8), "VISO_DELAY_MS": (20, INT16),
            "VISO_POS_X": (0.0, REAL32), "VISO_POS_Y": (0.0, REAL32), "VISO_POS_Z": (0.0, REAL32),
            "EK3_SRC1_POSXY": (6, INT8), "EK3_SRC1_VELXY": (6, INT8), "EK3_SRC1_POSZ": (1, INT8),
            "EK3_SRC1_VELZ": (6, INT8), "EK3_SRC1_YAW": (6, INT8), "GPS1_TYPE": (0, INT8),
            "RNGFND1_TYPE": (10, INT8), "RNGFND1_ORIENT": (25, INT8), "RNGFND1_MIN": (0.2, REAL32),
            "RNGFND1_MAX": (7.65, REAL32), "ARMING_CHECK": (1, INT32), "STAT_RUNTIME": (1390, UINT32)},
    streams={"HEARTBEAT": 1.0, "EKF_STATUS_REPORT": 1.0},
    timesync_period_us=10_000_000,
    accepted_frames=frozenset({apm.MAV_FRAME_LOCAL_FRD}),
    accepted_estimators=frozenset(range(0, 256)),
    fuse_after_us=20_000, vision_timeout_us=300_000, min_interval_us=20_000,
    boot_texts=((0.3, apm.MAV_SEVERITY_INFO, "EKF3 IMU0 initialised"),
                (0.3, apm.MAV_SEVERITY_INFO, "EKF3 IMU1 initialised"),
                (0.3, apm.MAV_SEVERITY_INFO, "AHRS: EKF3 active"),
                (1.7, apm.MAV_SEVERITY_INFO, "EKF3 IMU0 tilt alignment complete")),
    fused_texts=("EKF3 IMU0 is using external nav data", "EKF3 IMU1 is using external nav data"),
    not_fused_text="PreArm: VisOdom: not healthy",
    capabilities=64495, flight_sw_version=67567616,
)

PX4 = Profile(
    name="px4", autopilot=apm.MAV_AUTOPILOT_PX4, base_mode=29, custom_mode=50593792,
    system_status=apm.MAV_STATE_UNINIT,
    params={"_HASH_CHECK": (-8346085, INT32), "EKF2_EV_CTRL": (15, INT32), "EKF2_EV_DELAY": (20.0, REAL32),
            "EKF2_EV_QMIN": (0, INT32), "EKF2_EV_POS_X": (0.0, REAL32), "EKF2_EV_POS_Y": (0.0, REAL32),
            "EKF2_EV_POS_Z": (0.0, REAL32), "EKF2_HGT_REF": (3, INT32), "EKF2_GPS_CTRL": (0, INT32),
            "EKF2_RNG_CTRL": (1, INT32), "MAV_1_CONFIG": (102, INT32), "MAV_1_MODE": (2, INT32),
            "SER_TEL2_BAUD": (921600, INT32), "SYS_AUTOSTART": (10040, INT32)},
    streams={"ATTITUDE": 100.0, "ATTITUDE_QUATERNION": 50.0, "HIGHRES_IMU": 50.0, "ODOMETRY": 30.0,
             "LOCAL_POSITION_NED": 30.0, "ALTITUDE": 10.0, "ATTITUDE_TARGET": 10.0,
             "POSITION_TARGET_LOCAL_NED": 10.0, "SERVO_OUTPUT_RAW": 10.0, "VFR_HUD": 10.0, "GPS_RAW_INT": 8.0,
             "SYS_STATUS": 5.0, "EXTENDED_SYS_STATE": 5.0, "HEARTBEAT": 1.0, "ESTIMATOR_STATUS": 1.0,
             "MISSION_CURRENT": 1.0, "PING": 1.0, "SCALED_PRESSURE": 1.0, "SYSTEM_TIME": 1.0,
             "BATTERY_STATUS": 0.5, "VIBRATION": 0.5, "HOME_POSITION": 0.5},
    raw_streams={8: 1.0, 380: 0.5, 410: 0.12, 411: 0.33, 436: 0.5},
    timesync_period_us=100_000,
    accepted_frames=frozenset({apm.MAV_FRAME_LOCAL_NED, apm.MAV_FRAME_LOCAL_FRD}),
    accepted_estimators=frozenset({apm.MAV_ESTIMATOR_TYPE_VISION, apm.MAV_ESTIMATOR_TYPE_VIO,
                                   apm.MAV_ESTIMATOR_TYPE_MOCAP, apm.MAV_ESTIMATOR_TYPE_NAIVE,
                                   apm.MAV_ESTIMATOR_TYPE_UNKNOWN}),
    fuse_after_us=2_000_000, vision_timeout_us=500_000, min_interval_us=0,
    param_bytewise=True, capabilities=59647, flight_sw_version=17826047,
)

PROFILES = {"ardupilot": ARDUPILOT, "px4": PX4}


def profile(name: str) -> Profile:
    try:
        return PROFILES[name]
    except KeyError:
        raise ValueError(f"fake autopilot profile {name!r}: expected one of {', '.join(PROFILES)}") from None
