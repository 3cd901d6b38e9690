"""Copter RTL: climb to RTL_ALT (or stay higher), fly home at that altitude, then land there.

Phases: "climb" (set the climb goal), "climbing" (until the reference gets there), "return"
(until the reference is home and the vehicle within 1 m of it), "land" (``run_landing``).
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import TYPE_CHECKING

from autopilot.firmware.copter.mode_land import run_landing
from autopilot.firmware.mode import Mode
from autopilot.nav import NavState

if TYPE_CHECKING:
    from autopilot.firmware.copter import CopterFirmware

HOME_REACHED_M = 1.0  # horizontal distance from home at which the landing starts


class ModeRTL(Mode):
    fw: CopterFirmware
    allows_arming = False
    is_autopilot = True
    disarms_when_landed = True

    def __init__(self, fw: CopterFirmware, number: IntEnum) -> None:
        super().__init__(fw, number)
        self.phase = ""

    @property
    def is_landing(self) -> bool:  # type: ignore[override]
        return self.phase == "land"

    def enter(self) -> None:
        self.phase = "climb"

    def update(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        if self.phase == "land":
            return run_landing(self.fw, nav, dt_s)
        self._advance(nav)
        return self.fw.fly_to_goal(nav, dt_s)

    def _advance(self, nav: NavState) -> None:
        fw = self.fw
        ref = fw.reference
        if self.phase == "climb":
            home_d = fw.home_ned[2]
            ref.goal = (ref.point[0], ref.point[1], min(home_d - fw.params.get("RTL_ALT"), nav.down_m))
            self.phase = "climbing"
        elif self.phase == "climbing" and ref.reached():
            ref.goal = (fw.home_ned[0], fw.home_ned[1], ref.goal[2])  # home (DO_SET_HOME may move it)
            self.phase = "return"
        elif (
            self.phase == "return"
            and ref.reached()
            and math.hypot(nav.north_m - fw.home_ned[0], nav.east_m - fw.home_ned[1]) < HOME_REACHED_M
        ):
            self.phase = "land"
            fw.landing = True
            fw.landed_for_s = 0.0
