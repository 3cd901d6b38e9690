"""COMMAND_LONG / COMMAND_INT for the firmware: a table MAV_CMD -> handler.

A handler takes the firmware, the seven parameters (COMMAND_INT's x and y as floats) and the
frame (None for COMMAND_LONG) and returns the MAV_RESULT for the COMMAND_ACK. ``COMMON`` holds
what every vehicle class answers; a family extends it in its ``commands`` table (the copter's
takeoff and land). Commands about the link itself (message intervals, requests) are the MAVLink
endpoint's, not the firmware's.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

if TYPE_CHECKING:
    from autopilot.firmware.base import Firmware

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
DENIED = mavlink.MAV_RESULT_DENIED
FAILED = mavlink.MAV_RESULT_FAILED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED

FORCE_MAGIC = 21196  # COMPONENT_ARM_DISARM param2 that skips the checks (ArduPilot, PX4)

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
    if not math.isfinite(speed) or speed <= 0 or speed > fw.params.get("SPEED_MAX"):
        return DENIED
    fw.speed_override_mps = float(speed)
    return ACCEPTED


COMMON: Mapping[int, CommandHandler] = {
    mavlink.MAV_CMD_COMPONENT_ARM_DISARM: arm_disarm,
    mavlink.MAV_CMD_DO_SET_MODE: do_set_mode,
    mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: return_to_launch,
    mavlink.MAV_CMD_DO_CHANGE_SPEED: do_change_speed,
}
