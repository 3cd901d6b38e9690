"""Copter ALT_HOLD: the pilot flies the attitude, the autopilot the altitude (ArduCopter/mode_althold.cpp).

The roll and pitch sticks give lean angles, the yaw stick a yaw rate, and the throttle stick a climb
rate (``pilot.py``: zero in the dead band around the middle, without RC input and in an RC
failsafe) that moves the altitude target. On the ground a climb demand takes off; low and still for
a second with no climb asked, the vehicle has landed. Horizontally nothing is held: a level
attitude drifts with the wind, as ArduPilot's ALT_HOLD does.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from autopilot.firmware.base import NavOutput
from autopilot.firmware.mode import Mode
from autopilot.nav import NavState
from autopilot.pid import wrap_pi

if TYPE_CHECKING:
    from autopilot.firmware.copter import CopterFirmware


class ModeAltHold(Mode):
    fw: CopterFirmware
    requires_position = False
    runs_on_ground = True  # a climb demand takes off

    def enter(self) -> None:
        self.fw.pilot.climb_mps = 0.0

    def update(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        fw = self.fw
        pilot = fw.pilot
        climb = pilot.climb_rate(dt_s)
        ref = fw.reference
        if fw.pilot_takeoff_or_landed(nav, dt_s, climb):
            return fw.idle_outputs()
        roll, pitch = pilot.lean_angles()
        if pilot.active:
            ref.yaw_rad = wrap_pi(ref.yaw_rad + pilot.yaw_rate() * dt_s)
        down = ref.point[2] - climb * dt_s
        ref.point = [nav.north_m, nav.east_m, down]
        ref.goal = (nav.north_m, nav.east_m, down)
        fw.nav_output = NavOutput(ref.yaw_rad, ref.yaw_rad, 0.0, nav.down_m - down)
        sp = fw.setpoints.make(roll_rad=roll, pitch_rad=pitch, down_m=down, yaw_rad=ref.yaw_rad)
        return tuple(fw.controller.update(nav, sp, dt_s))
