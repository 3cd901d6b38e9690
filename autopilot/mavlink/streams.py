"""Telemetry streams: ArduPilot's SRn_ groups and the schedule each link keeps on sim time.

A link's rate per group comes from the SRn_ parameters of its slot (REQUEST_DATA_STREAM changes
it for that link only); SET_MESSAGE_INTERVAL overrides one message. A message is due when its
next time comes; falling behind (a long frame) resumes the rate without a burst.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

# Stream groups as ArduPilot's SRn_ parameters (GCS_Mavlink.cpp's STREAM_* tables of Rover and Copter,
# docs/reference/ardupilot.md §1.3 and §12), the ones this vehicle has, plus EXTENDED_SYS_STATE
# (MAVSDK reads the landed state from it) and POSITION_TARGET_LOCAL_NED (the guided target echo).
STREAM_GROUPS: dict[str, tuple[str, ...]] = {
    "RAW_SENS": ("RAW_IMU", "SCALED_IMU", "SCALED_PRESSURE"),
    "EXT_STAT": (
        "SYS_STATUS",
        "POWER_STATUS",
        "MEMINFO",
        "GPS_RAW_INT",
        "NAV_CONTROLLER_OUTPUT",
        "POSITION_TARGET_LOCAL_NED",
        "EXTENDED_SYS_STATE",
        "MISSION_CURRENT",  # in ArduPilot's EXT_STAT group too (MSG_CURRENT_WAYPOINT)
        "FENCE_STATUS",  # only while the fence is enabled
    ),
    "POSITION": ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"),
    # SIMSTATE / SIM_STATE: the simulator's truth, in EXTRA1 as ArduPilot SITL streams SIMSTATE.
    "EXTRA1": ("ATTITUDE", "AHRS2", "SIMSTATE", "SIM_STATE"),
    "EXTRA2": ("VFR_HUD",),
    "EXTRA3": ("SYSTEM_TIME", "BATTERY_STATUS", "EKF_STATUS_REPORT", "VIBRATION"),
    "RC_CHAN": ("SERVO_OUTPUT_RAW", "RC_CHANNELS"),
}
# REQUEST_DATA_STREAM stream ids -> groups (MAV_DATA_STREAM).
DATA_STREAM_GROUPS: dict[int, tuple[str, ...]] = {
    mavlink.MAV_DATA_STREAM_ALL: tuple(STREAM_GROUPS),
    mavlink.MAV_DATA_STREAM_RAW_SENSORS: ("RAW_SENS",),
    mavlink.MAV_DATA_STREAM_EXTENDED_STATUS: ("EXT_STAT",),
    mavlink.MAV_DATA_STREAM_RC_CHANNELS: ("RC_CHAN",),
    mavlink.MAV_DATA_STREAM_RAW_CONTROLLER: (),
    mavlink.MAV_DATA_STREAM_POSITION: ("POSITION",),
    mavlink.MAV_DATA_STREAM_EXTRA1: ("EXTRA1",),
    mavlink.MAV_DATA_STREAM_EXTRA2: ("EXTRA2",),
    mavlink.MAV_DATA_STREAM_EXTRA3: ("EXTRA3",),
}
GROUP_OF = {name: group for group, names in STREAM_GROUPS.items() for name in names}
HEARTBEAT_INTERVAL_S = 1.0
# Messages a client may request once (REQUEST_MESSAGE) or give an interval (SET_MESSAGE_INTERVAL).
ON_REQUEST = ("HOME_POSITION", "AUTOPILOT_VERSION", "HEARTBEAT")
MSG_IDS = {name: getattr(mavlink, f"MAVLINK_MSG_ID_{name}") for name in (*GROUP_OF, *ON_REQUEST)}
MSG_NAMES = {v: k for k, v in MSG_IDS.items()}
MAX_STREAM_HZ = 50.0  # REQUEST_DATA_STREAM rates are capped here
MIN_INTERVAL_US = 1000  # SET_MESSAGE_INTERVAL: at most 1 kHz (ArduPilot's floor, 1 ms)
MAX_INTERVAL_US = 2**31 - 1  # what MESSAGE_INTERVAL.interval_us (int32) can report, about 35.8 min


class LinkStreams:
    """One link's stream rates and schedule."""

    def __init__(self) -> None:
        self.group_hz: dict[str, float] = {}
        self.overrides: dict[str, float] = {}  # message -> interval_s; <= 0 = stopped
        self.schedule: dict[str, list[float]] = {}  # message -> [interval_s, next_due_s]

    def interval_s(self, name: str) -> float:
        """Current interval of stream ``name`` on this link (<= 0 = off)."""
        if name in self.overrides:
            return self.overrides[name]
        if name == "HEARTBEAT":
            return HEARTBEAT_INTERVAL_S
        group = GROUP_OF.get(name)
        hz = self.group_hz.get(group, 0.0) if group else 0.0
        return 1.0 / hz if hz > 0 else -1.0

    def reschedule(self, now_s: float) -> None:
        """Rebuild the schedule after a rate changed; unchanged streams keep their next time."""
        names = (
            "HEARTBEAT",
            *GROUP_OF,
            *[n for n in self.overrides if n not in GROUP_OF and n != "HEARTBEAT"],
        )
        new: dict[str, list[float]] = {}
        for name in names:
            interval = self.interval_s(name)
            if interval <= 0:
                continue
            old = self.schedule.get(name)
            if old is not None and old[0] == interval:
                new[name] = old
            else:
                new[name] = [interval, now_s]
        self.schedule = new

    def set_interval(self, name: str, interval_us: float, now_s: float) -> bool:
        """SET_MESSAGE_INTERVAL: 0 = back to the default rate, -1 = stop, else every interval_us
        (to the nearest microsecond). False, and nothing changed, for what has no meaning or could
        not be reported back: non-finite, below -1, faster than MIN_INTERVAL_US, or beyond
        GET_MESSAGE_INTERVAL's int32 (ArduPilot clamps the last two to 1 ms and 60 s instead)."""
        if not math.isfinite(interval_us):
            return False
        us = round(interval_us)
        if us == 0:
            self.overrides.pop(name, None)
        elif us == -1:
            self.overrides[name] = -1.0
        elif MIN_INTERVAL_US <= us <= MAX_INTERVAL_US:
            self.overrides[name] = interval_us * 1e-6  # as given: a ground station's rates stay exact
        else:
            return False
        self.reschedule(now_s)
        return True

    def set_group_rates(self, groups: tuple[str, ...], hz: float, now_s: float) -> None:
        """REQUEST_DATA_STREAM: these groups at ``hz`` (0 = stop)."""
        for group in groups:
            self.group_hz[group] = min(hz, MAX_STREAM_HZ)
        self.reschedule(now_s)
