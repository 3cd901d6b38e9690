"""Rover LOITER: keep station where the mode was entered (or armed)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from autopilot.firmware.mode import Mode
from autopilot.firmware.setpoints import GuidedTarget
from autopilot.nav import NavState

if TYPE_CHECKING:
    from autopilot.firmware.rover import RoverFirmware


class ModeLoiter(Mode):
    fw: RoverFirmware
    is_autopilot = True

    def enter(self) -> None:
        self.fw.hold_point = self.fw.here()

    def on_arm(self) -> None:
        if self.fw.target is None:
            self.fw.hold_point = self.fw.here()

    def update(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        return self.fw.keep_station(nav, dt_s)

    def position_target(self) -> GuidedTarget | None:
        return self.fw.hold_target()
