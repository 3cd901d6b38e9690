"""Home and go-to for every firmware: DO_SET_HOME, DO_REPOSITION, guided go-to items, MISSION_START.

A mixin of ``Firmware`` (autopilot.firmware.base), kept apart so the base stays about arming, modes and
the update loop. Home is kept apart from the EKF origin (``Firmware.home``, the origin of {G}) as
ArduPilot keeps them: HOME_POSITION, RTL and altitudes "above home" use ``home_point``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.firmware.commands import ACCEPTED, DENIED, FAILED, SPEED_MAX
from autopilot.firmware.setpoints import GuidedTarget
from autopilot.geodetic import Home, geodetic_to_ned, ned_to_geodetic

if TYPE_CHECKING:
    from autopilot.firmware.base import Firmware

HOME_MAX_FROM_ORIGIN_M = 50_000.0  # AP_AHRS: home may not be set farther than this from the EKF origin


class HomeAndGoto:
    """Methods of ``Firmware`` (``self`` is one)."""

    def here3(self: Firmware) -> tuple[float, float, float]:
        n = self.nav
        return (n.north_m, n.east_m, n.down_m) if n is not None else (0.0, 0.0, 0.0)

    def set_home(self: Firmware, lat_deg: float, lon_deg: float, alt_m: float) -> bool:
        """DO_SET_HOME: refused beyond 50 km of the EKF origin (AP_AHRS's EKF_ORIGIN_MAX_DIST_M)."""
        if not (math.isfinite(lat_deg) and math.isfinite(lon_deg) and math.isfinite(alt_m)):
            return False
        if not (-90.0 < lat_deg < 90.0 and -180.0 <= lon_deg <= 180.0):
            return False
        ned = geodetic_to_ned(self.home, lat_deg, lon_deg, alt_m)
        if math.hypot(ned[0], ned[1]) > HOME_MAX_FROM_ORIGIN_M:
            return False
        self.home_point = Home(lat_deg, lon_deg, alt_m, self.home.heading_deg)
        self.home_ned = ned
        self.events.append("home")
        return True

    def set_home_here(self: Firmware) -> bool:
        if not self.ekf_ready:
            return False
        lat, lon, alt = ned_to_geodetic(self.home, *self.here3())
        return self.set_home(lat, lon, alt)

    def guided_goto(self: Firmware, north_m: float, east_m: float, down_m: float | None) -> bool:
        """A position target from DO_REPOSITION or a MISSION_ITEM_INT with current = 2, through the
        guided mode's own target handling (as a SET_POSITION_TARGET would be)."""
        mode = self.flight_mode
        if not mode.in_guided_mode or self.nav is None:
            return False
        target = GuidedTarget(self.time_s, north_m, east_m, down_m)
        reason = mode.target_refusal(target)
        if reason:
            self.say(f"Guided: {reason}", mavlink.MAV_SEVERITY_WARNING, key="refused")
            return False
        self.target = target
        mode.set_target(target)
        return True

    def reposition(
        self: Firmware, north_m: float, east_m: float, down_m: float | None, speed_mps: float | None
    ) -> int:
        """DO_REPOSITION (Rover's order: GUIDED first, then the speed, then the target)."""
        if not self.flight_mode.in_guided_mode and self.set_mode(self.guided_mode) != ACCEPTED:
            return FAILED
        if speed_mps is not None:
            self.speed_override_mps = min(speed_mps, self.params.get(SPEED_MAX))
        return ACCEPTED if self.guided_goto(north_m, east_m, down_m) else FAILED

    def mission_start(self: Firmware) -> int:
        """MAV_CMD_MISSION_START: switch to AUTO (which starts or resumes the mission)."""
        return self.set_mode(self.auto_mode)

    def change_vertical_speed(self: Firmware, speed_type: int, speed_mps: float) -> int:
        """DO_CHANGE_SPEED of the climb or descent speed: a surface vehicle has none."""
        return DENIED

    def guided_change_alt(self: Firmware, down_m: float) -> None:
        """MISSION_ITEM_INT with current = 3 (an altitude change): nothing on a surface vehicle."""

    def attitude_target(
        self,
        type_mask: int,
        q: tuple[float, float, float, float],
        rates: tuple[float, float, float],
        thrust: float,
    ) -> bool:
        """SET_ATTITUDE_TARGET; only a family that flies by attitude takes it."""
        return False
