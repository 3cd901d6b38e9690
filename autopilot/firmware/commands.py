"""COMMAND_LONG / COMMAND_INT for the firmware: a table MAV_CMD -> handler.

A handler takes the firmware, the seven parameters (COMMAND_INT's x and y as floats) and the
frame (None for COMMAND_LONG) and returns the MAV_RESULT for the COMMAND_ACK. ``COMMON`` holds
what every vehicle class answers; a family extends it in its ``commands`` table (the copter's
takeoff and land). Commands about the link itself (message intervals, requests) are the MAVLink
endpoint's, not the firmware's. The mission and go-to commands follow ArduPilot's handlers
(GCS_Common.cpp, Rover/GCS_MAVLink_Rover.cpp, ArduCopter/GCS_MAVLink_Copter.cpp; docs/reference/
ardupilot.md §8.5).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.firmware.setpoints import GLOBAL_ABSOLUTE_FRAMES, GLOBAL_RELATIVE_FRAMES
from autopilot.geodetic import geodetic_to_ned
from autopilot.parameters import PROJECT_PREFIX

SPEED_MAX = f"{PROJECT_PREFIX}SPEED_MAX"

if TYPE_CHECKING:
    from autopilot.firmware.base import Firmware

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
DENIED = mavlink.MAV_RESULT_DENIED
FAILED = mavlink.MAV_RESULT_FAILED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED

FORCE_MAGIC = 21196  # COMPONENT_ARM_DISARM param2 that skips the checks (ArduPilot, PX4)
REBOOT_FORCE_MAGIC = 20190226  # PREFLIGHT_REBOOT_SHUTDOWN param4 that reboots an armed vehicle

CommandHandler = Callable[["Firmware", tuple[float, ...], "int | None"], int]


def arm_disarm(fw: Firmware, p: tuple[float, ...], frame: int | None) -> int:
    force = p[1] == FORCE_MAGIC
    if p[0] == 1:
        return fw.arm(force)
    if p[0] == 0:
        return fw.disarm(force)
    return DENIED


def do_set_mode(fw: Firmware, p: tuple[float, ...], frame: int | None) -> int:
    if not math.isfinite(p[0]) or not math.isfinite(p[1]):
        return DENIED
    if not int(p[0]) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return DENIED
    return fw.set_mode(int(p[1]))


def return_to_launch(fw: Firmware, p: tuple[float, ...], frame: int | None) -> int:
    return fw.set_mode(fw.rtl_mode)


def do_change_speed(fw: Firmware, p: tuple[float, ...], frame: int | None) -> int:
    speed = p[1]
    if speed == -1:  # "no change" in the spec
        return ACCEPTED
    if not math.isfinite(speed) or speed <= 0 or speed > fw.params.get(SPEED_MAX):
        return DENIED
    if int(p[0]) in (mavlink.SPEED_TYPE_CLIMB_SPEED, mavlink.SPEED_TYPE_DESCENT_SPEED):
        return fw.change_vertical_speed(int(p[0]), float(speed))
    fw.speed_override_mps = float(speed)
    return ACCEPTED


def mission_start(fw: Firmware, p: tuple[float, ...], frame: int | None) -> int:
    """MISSION_START: AUTO; a first or last item other than 0 is not supported (DENIED)."""
    if p[0] != 0 or p[1] != 0:
        return DENIED
    return fw.mission_start()


def loiter_unlimited(fw: Firmware, p: tuple[float, ...], frame: int | None) -> int:
    """NAV_LOITER_UNLIM as a command: LOITER (ArduCopter's handler; see docs/sitl.md for Rover)."""
    return fw.set_mode(fw.loiter_mode)


def _location(p: tuple[float, ...], frame: int | None) -> tuple[int, int, float, int] | None:
    """(lat e7, lon e7, alt, frame) of a command's position: COMMAND_INT's x, y are integers; COMMAND_LONG
    gives degrees in param5/6 and is read as altitude above home (GCS_Common's conversion)."""
    if frame is None:
        lat, lon = p[4], p[5]
        if not (math.isfinite(lat) and math.isfinite(lon)):
            return None
        return int(round(lat * 1e7)), int(round(lon * 1e7)), p[6], mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
    return int(p[4]), int(p[5]), p[6], frame


def _amsl(fw: Firmware, alt: float, frame: int) -> float | None:
    if frame in GLOBAL_ABSOLUTE_FRAMES:
        return alt
    if frame in GLOBAL_RELATIVE_FRAMES:
        return alt + fw.home_point.alt_m
    return None


def do_set_home(fw: Firmware, p: tuple[float, ...], frame: int | None) -> int:
    """DO_SET_HOME: param1 = 1 (or no position) sets home here, else at the given position."""
    loc = _location(p, frame)
    if p[0] == 1 or loc is None or (loc[0] == 0 and loc[1] == 0):
        return ACCEPTED if fw.set_home_here() else FAILED
    lat, lon, alt, frm = loc
    if frame is None:
        frm = mavlink.MAV_FRAME_GLOBAL  # COMMAND_LONG DO_SET_HOME: param7 is above sea level
    amsl = _amsl(fw, alt, frm) if math.isfinite(alt) else None
    if amsl is None or abs(lat) > 900_000_000 or abs(lon) > 1_800_000_000:
        return DENIED
    return ACCEPTED if fw.set_home(lat * 1e-7, lon * 1e-7, amsl) else FAILED


def do_reposition(fw: Firmware, p: tuple[float, ...], frame: int | None) -> int:
    """DO_REPOSITION: go to a position in GUIDED (param2 bit CHANGE_MODE switches to it); param1 a
    ground speed (> 0), altitude NaN = keep the current one."""
    change_mode = int(p[1]) & mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE if math.isfinite(p[1]) else 0
    if not fw.flight_mode.in_guided_mode and not change_mode:
        return DENIED
    loc = _location(p, frame)
    if loc is None:
        return DENIED
    lat, lon, alt, frm = loc
    if (lat == 0 and lon == 0) or abs(lat) > 900_000_000 or abs(lon) > 1_800_000_000:
        return DENIED
    if math.isnan(alt):
        down = None
    else:
        amsl = _amsl(fw, alt, frm)
        if amsl is None or abs(alt) > 83_000.0:
            return DENIED
        down = fw.home.alt_m - amsl
    north, east, _ = geodetic_to_ned(fw.home, lat * 1e-7, lon * 1e-7, fw.home.alt_m)
    return fw.reposition(north, east, down, p[0] if math.isfinite(p[0]) and p[0] > 0 else None)


def do_set_mission_current(fw: Firmware, p: tuple[float, ...], frame: int | None) -> int:
    """DO_SET_MISSION_CURRENT (what MAVProxy's ``wp set`` sends first): param1 = the item."""
    if not math.isfinite(p[0]) or p[0] < 0:
        return DENIED
    ok = fw.missions.set_current(int(p[0]))
    if ok:
        fw.events.append("mission_current")
    return ACCEPTED if ok else FAILED


def flight_termination(fw: Firmware, p: tuple[float, ...], frame: int | None) -> int:
    """DO_FLIGHTTERMINATION: param1 > 0.5 disarms at once, flying or not (GCS_MAVLINK::
    handle_flight_termination's fall-back without an advanced failsafe): the motors stop."""
    if not (math.isfinite(p[0]) and p[0] > 0.5):
        return FAILED
    if fw.armed:
        fw.say("Flight terminated", mavlink.MAV_SEVERITY_CRITICAL)
        fw.do_disarm(fw.disarm_text)
    return ACCEPTED


def fence_enable(fw: Firmware, p: tuple[float, ...], frame: int | None) -> int:
    """DO_FENCE_ENABLE: param1 0 off, 1 on (for the flight: FENCE_ENABLE is not changed), 2 floor off."""
    if p[0] == 0:
        fw.fence.enabled_override = False
        fw.fence.breaches = 0
    elif p[0] == 1:
        fw.fence.enabled_override = True
    elif p[0] != 2:  # no floor fence here: nothing to switch off
        return FAILED
    return ACCEPTED


def preflight_reboot(fw: Firmware, p: tuple[float, ...], frame: int | None) -> int:
    """PREFLIGHT_REBOOT_SHUTDOWN: param1 1 (or 3, to the bootloader) restarts the firmware once the
    ACK is out (GCS_MAVLINK::handle_preflight_reboot); refused while armed unless param4 is
    20190226; anything else UNSUPPORTED."""
    if fw.armed and p[3] != REBOOT_FORCE_MAGIC:
        return FAILED
    if p[0] not in (1, 3):
        return UNSUPPORTED
    fw.events.append("reboot")
    return ACCEPTED


COMMON: Mapping[int, CommandHandler] = {
    mavlink.MAV_CMD_DO_FLIGHTTERMINATION: flight_termination,
    mavlink.MAV_CMD_DO_FENCE_ENABLE: fence_enable,
    mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: preflight_reboot,
    mavlink.MAV_CMD_COMPONENT_ARM_DISARM: arm_disarm,
    mavlink.MAV_CMD_DO_SET_MODE: do_set_mode,
    mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: return_to_launch,
    mavlink.MAV_CMD_DO_CHANGE_SPEED: do_change_speed,
    mavlink.MAV_CMD_MISSION_START: mission_start,
    mavlink.MAV_CMD_NAV_LOITER_UNLIM: loiter_unlimited,
    mavlink.MAV_CMD_DO_SET_HOME: do_set_home,
    mavlink.MAV_CMD_DO_REPOSITION: do_reposition,
    mavlink.MAV_CMD_DO_SET_MISSION_CURRENT: do_set_mission_current,
}
