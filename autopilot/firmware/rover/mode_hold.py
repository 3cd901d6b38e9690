"""Rover HOLD: thrusters off (a boat drifts); the boot mode, reported as STANDBY."""

from __future__ import annotations

from typing import TYPE_CHECKING

from autopilot.firmware.mode import Mode
from autopilot.nav import NavState

if TYPE_CHECKING:
    from autopilot.firmware.rover import RoverFirmware


class ModeHold(Mode):
    fw: RoverFirmware
    requires_position = False

    def update(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        return self.fw.stop(nav)
