"""mavnav: MAVLink companion-computer navigation bridge (drivers → EKF → PX4/ArduPilot)."""

__version__ = "0.2.0"
