"""Copter LAND: descend at LAND_SPEED over the held point; disarm on touchdown.

Touchdown is ``CopterFirmware.landed_check``: below 0.5 m with |vd| < 0.1 m/s for a second.
Entered on the ground it disarms at once. RTL's last phase is this landing too (``run_landing``).
Entered by a failsafe, it first holds for 4 s (ArduCopter's set_mode_land_with_pause).
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import TYPE_CHECKING

from autopilot.firmware.base import NavOutput
from autopilot.firmware.mode import Mode
from autopilot.nav import NavState

if TYPE_CHECKING:
    from autopilot.firmware.copter import CopterFirmware


def run_landing(fw: CopterFirmware, nav: NavState, dt_s: float) -> tuple[float, ...]:
    """One step of the landing: hold the horizontal reference, descend at LAND_SPEED (slower for
    the last metres is left to the controller's vertical-speed loop)."""
    fw.landing = True
    if fw.landed_check(nav, dt_s):
        fw.flying = fw.landing = False
        fw.do_disarm("Land complete, disarming")
        return fw.idle_outputs()
    ref = fw.reference
    ref.move(dt_s, fw.params.get("WPNAV_ACCEL"), fw.wp_speed_mps, 0.0, 0.0)
    r = ref.point
    fw.nav_output = NavOutput(ref.yaw_rad, ref.yaw_rad, math.hypot(r[0] - nav.north_m, r[1] - nav.east_m))
    sp = fw.setpoints.make(north_m=r[0], east_m=r[1], vd_mps=fw.params.get("LAND_SPEED"), yaw_rad=ref.yaw_rad)
    return tuple(fw.controller.update(nav, sp, dt_s))


class ModeLand(Mode):
    fw: CopterFirmware
    requires_position = False
    allows_arming = False
    is_autopilot = True
    disarms_when_landed = True
    is_landing = True

    def __init__(self, fw: CopterFirmware, number: IntEnum) -> None:
        super().__init__(fw, number)
        self.pause_until_s = 0.0  # a failsafe's LAND holds until then before descending

    def enter(self) -> None:
        self.fw.landing = self.fw.flying
        self.fw.landed_for_s = 0.0
        self.pause_until_s = 0.0

    def update(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        if self.fw.time_s < self.pause_until_s:
            return self.fw.fly_to_goal(nav, dt_s)  # the reference holds where the mode was entered
        return run_landing(self.fw, nav, dt_s)
