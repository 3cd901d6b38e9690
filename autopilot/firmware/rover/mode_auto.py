"""Rover AUTO: would fly the mission; there are no missions on board yet, so it is refused."""

from __future__ import annotations

from typing import TYPE_CHECKING

from autopilot.firmware.mode import Mode
from autopilot.nav import NavState

if TYPE_CHECKING:
    from autopilot.firmware.rover import RoverFirmware


class ModeAuto(Mode):
    fw: RoverFirmware
    allows_arming = False
    is_autopilot = True

    def refusal(self) -> str:
        return super().refusal() or "no mission"

    def update(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        return self.fw.keep_station(nav, dt_s)
