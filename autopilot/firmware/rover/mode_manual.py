"""Rover MANUAL: the pilot's sticks drive the thrusters. There is no RC input here, so they rest."""

from __future__ import annotations

from typing import TYPE_CHECKING

from autopilot.firmware.mode import Mode
from autopilot.nav import NavState

if TYPE_CHECKING:
    from autopilot.firmware.rover import RoverFirmware


class ModeManual(Mode):
    fw: RoverFirmware
    requires_position = False
    has_manual_input = True

    def update(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        return self.fw.stop(nav)
