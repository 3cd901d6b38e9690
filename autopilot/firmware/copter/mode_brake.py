"""Copter BRAKE: stop at WPNAV_ACCEL and hold there. Not armable (ArduCopter's BRAKE is not either)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from autopilot.firmware.mode import Mode
from autopilot.nav import NavState

if TYPE_CHECKING:
    from autopilot.firmware.copter import CopterFirmware


class ModeBrake(Mode):
    fw: CopterFirmware
    allows_arming = False
    is_autopilot = True

    def enter(self) -> None:
        self.fw.brake_to_stop()

    def update(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        return self.fw.fly_to_goal(nav, dt_s)
