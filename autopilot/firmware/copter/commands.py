"""The copter's own commands: NAV_TAKEOFF (GUIDED, armed, on the ground) and NAV_LAND."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.firmware.commands import ACCEPTED, DENIED, FAILED

if TYPE_CHECKING:
    from autopilot.firmware.copter import CopterFirmware

TAKEOFF_ALT_MAX_M = 1000.0
_TAKEOFF_FRAMES = (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)


def takeoff(fw: CopterFirmware, p: tuple[float, ...], frame: int | None) -> int:
    """Climb straight up to param7 metres above home on the moving reference."""
    if frame is not None and frame not in _TAKEOFF_FRAMES:
        return DENIED
    alt = p[6]
    if not math.isfinite(alt) or not 0.0 < alt <= TAKEOFF_ALT_MAX_M:
        fw.say("Takeoff: altitude must be in (0, 1000] m", mavlink.MAV_SEVERITY_WARNING)
        return DENIED
    if not fw.flight_mode.in_guided_mode:
        fw.say("Takeoff: mode must be GUIDED", mavlink.MAV_SEVERITY_WARNING)
        return FAILED
    if not fw.armed:
        fw.say("Takeoff: not armed", mavlink.MAV_SEVERITY_WARNING)
        return FAILED
    if fw.flying:
        fw.say("Takeoff: already flying", mavlink.MAV_SEVERITY_WARNING)
        return FAILED
    ref = fw.reference
    ref.hold(fw.nav)
    ref.goal = (ref.point[0], ref.point[1], -alt)
    fw.flying = fw.taking_off = True
    fw.auto_armed = True  # a commanded takeoff lets AUTO fly on from here
    fw.target = None
    fw.say(f"Takeoff to {alt:g} m")
    return ACCEPTED


def land(fw: CopterFirmware, p: tuple[float, ...], frame: int | None) -> int:
    return fw.set_mode(fw.land_mode)
