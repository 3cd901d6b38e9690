"""Copter STABILIZE: the pilot flies the attitude and throttle. Without RC sticks here it holds
level flight at zero climb rate; the boot mode."""

from __future__ import annotations

from typing import TYPE_CHECKING

from autopilot.firmware.mode import Mode
from autopilot.nav import NavState

if TYPE_CHECKING:
    from autopilot.firmware.copter import CopterFirmware


class ModeStabilize(Mode):
    fw: CopterFirmware
    requires_position = False

    def update(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        return self.fw.level_hold(nav, dt_s)
