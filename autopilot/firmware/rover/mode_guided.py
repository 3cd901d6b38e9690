"""Rover GUIDED: velocity, heading, turn-rate or position targets from a ground station.

Entering it starts a loiter where the boat is. A velocity target sets speed |(vn, ve)| and
heading atan2(ve, vn) unless a yaw is given (ArduPilot Rover); a turn rate integrates the held
heading. Without a new velocity, heading or rate target for GUID_TIMEOUT the boat loiters
(docs/reference/ardupilot.md §2.3); a position target persists.
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.firmware.base import SPEED_MAX, NavOutput
from autopilot.firmware.mode import Mode
from autopilot.firmware.setpoints import GuidedTarget
from autopilot.nav import NavState
from autopilot.pid import wrap_pi

if TYPE_CHECKING:
    from autopilot.firmware.rover import RoverFirmware


class ModeGuided(Mode):
    fw: RoverFirmware
    is_autopilot = True
    in_guided_mode = True

    def __init__(self, fw: RoverFirmware, number: IntEnum) -> None:
        super().__init__(fw, number)
        self._heading_ref: float | None = None  # the heading a turn-rate target integrates

    def enter(self) -> None:
        self._heading_ref = None
        self.fw.hold_point = self.fw.here()

    def on_arm(self) -> None:
        if self.fw.target is None:
            self.fw.hold_point = self.fw.here()

    def set_target(self, target: GuidedTarget) -> None:
        fw = self.fw
        if target.has_position:
            if fw.hold_point != (target.north_m, target.east_m):
                fw.holding = False
            fw.hold_point = (target.north_m, target.east_m)  # type: ignore[assignment]
        else:
            fw.hold_point = None
            if target.yaw_rate_radps is not None and self._heading_ref is None and fw.nav is not None:
                self._heading_ref = fw.nav.yaw_rad

    def guided_timeout(self) -> None:
        fw = self.fw
        timeout = fw.params.get("GUID_TIMEOUT")
        fw.say(f"Guided: target not received last {timeout:g} secs, loitering", mavlink.MAV_SEVERITY_WARNING)
        fw.set_mode(fw.loiter_mode)

    def update(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        t = self.fw.target
        if t is not None and not t.has_position:
            return self._velocity_control(nav, t, dt_s)
        return self.fw.keep_station(nav, dt_s)

    def _velocity_control(self, nav: NavState, t: GuidedTarget, dt_s: float) -> tuple[float, ...]:
        fw = self.fw
        speed = 0.0
        heading = self._heading_ref if self._heading_ref is not None else nav.yaw_rad
        if t.has_velocity:
            speed = min(math.hypot(t.vn_mps, t.ve_mps), fw.params.get(SPEED_MAX))  # type: ignore[arg-type]
            if speed > 1e-3:
                heading = math.atan2(t.ve_mps, t.vn_mps)  # type: ignore[arg-type]
        if t.yaw_rad is not None:
            heading = t.yaw_rad
        elif t.yaw_rate_radps is not None:
            heading = wrap_pi(heading + t.yaw_rate_radps * dt_s)
        self._heading_ref = heading
        fw.nav_output = NavOutput(heading, heading, 0.0, 0.0, speed - nav.ground_speed_mps)
        return tuple(fw.controller.update(nav, heading, speed, dt_s))

    def position_target(self) -> GuidedTarget | None:
        if self.fw.target is not None:
            return self.fw.target
        return self.fw.hold_target()
