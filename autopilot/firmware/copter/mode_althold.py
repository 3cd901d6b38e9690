"""Copter ALT_HOLD: the pilot flies the attitude, the autopilot the altitude. Without RC sticks
here it holds level flight at zero climb rate, as STABILIZE does."""

from __future__ import annotations

from typing import TYPE_CHECKING

from autopilot.firmware.mode import Mode
from autopilot.nav import NavState

if TYPE_CHECKING:
    from autopilot.firmware.copter import CopterFirmware


class ModeAltHold(Mode):
    fw: CopterFirmware
    requires_position = False

    def update(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        return self.fw.level_hold(nav, dt_s)
