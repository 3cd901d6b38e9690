"""Rover RTL: drive home and keep station there."""

from __future__ import annotations

from typing import TYPE_CHECKING

from autopilot.firmware.mode import Mode
from autopilot.firmware.setpoints import GuidedTarget
from autopilot.nav import NavState

if TYPE_CHECKING:
    from autopilot.firmware.rover import RoverFirmware


class ModeRTL(Mode):
    fw: RoverFirmware
    allows_arming = False
    is_autopilot = True

    def enter(self) -> None:
        self.fw.hold_point = self.fw.home_ned[:2]  # home (the origin of {G} unless DO_SET_HOME moved it)

    def update(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        return self.fw.keep_station(nav, dt_s)

    def position_target(self) -> GuidedTarget | None:
        return self.fw.hold_target()
