"""Copter LOITER: hold position and altitude; the sticks move the vehicle (ArduCopter/mode_loiter.cpp).

Entered, it brakes at WPNAV_ACCEL from the current speed and holds where it stops. With RC input the
roll and pitch sticks ask a horizontal velocity (up to LOIT_SPEED, in the heading's frame, slewed at
WPNAV_ACCEL), the yaw stick a yaw rate and the throttle a climb rate (``pilot.py``); sticks back in
the middle, it brakes and holds again. On the ground a climb demand takes off.
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import TYPE_CHECKING

from autopilot.firmware.base import NavOutput
from autopilot.firmware.mode import Mode
from autopilot.nav import NavState
from autopilot.pid import wrap_pi

if TYPE_CHECKING:
    from autopilot.firmware.copter import CopterFirmware


class ModeLoiter(Mode):
    fw: CopterFirmware
    is_autopilot = True
    runs_on_ground = True  # with RC, a climb demand takes off

    def __init__(self, fw: CopterFirmware, number: IntEnum) -> None:
        super().__init__(fw, number)
        self._moving = False  # the sticks are asking a velocity

    def enter(self) -> None:
        self._moving = False
        self.fw.pilot.climb_mps = 0.0
        self.fw.brake_to_stop()

    def update(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        fw = self.fw
        pilot = fw.pilot
        if not pilot.active:  # no sticks: hold where it stopped
            if not fw.flying:
                return fw.idle_outputs()
            return fw.fly_to_goal(nav, dt_s)
        climb = pilot.climb_rate(dt_s)
        if fw.pilot_takeoff_or_landed(nav, dt_s, climb):
            return fw.idle_outputs()
        ref = fw.reference
        ref.yaw_rad = wrap_pi(ref.yaw_rad + pilot.yaw_rate() * dt_s)
        forward, right = pilot.loiter_velocity()
        dz = -climb * dt_s
        if forward == 0.0 and right == 0.0:
            if self._moving:
                self._moving = False
                ref.velocity = None
                ref.hold_keep_yaw(nav)
                fw.brake_to_stop()
            ref.point[2] += dz
            g = ref.goal
            ref.goal = (g[0], g[1], g[2] + dz)
            return fw.fly_to_goal(nav, dt_s)
        self._moving = True
        cy, sy = math.cos(nav.yaw_rad), math.sin(nav.yaw_rad)
        vn, ve = cy * forward - sy * right, sy * forward + cy * right
        if ref.velocity is None:
            ref.velocity = (nav.vn_mps, nav.ve_mps)
        dvn, dve = vn - ref.velocity[0], ve - ref.velocity[1]
        dv = math.hypot(dvn, dve)
        max_dv = fw.params.get("WPNAV_ACCEL") * dt_s
        if dv > max_dv:
            vn, ve = ref.velocity[0] + dvn * max_dv / dv, ref.velocity[1] + dve * max_dv / dv
        ref.velocity = (vn, ve)
        down = ref.point[2] + dz
        ref.point = [nav.north_m, nav.east_m, down]
        ref.goal = (nav.north_m, nav.east_m, down)
        fw.nav_output = NavOutput(ref.yaw_rad, math.atan2(ve, vn), 0.0, nav.down_m - down)
        sp = fw.setpoints.make(vn_mps=vn, ve_mps=ve, down_m=down, yaw_rad=ref.yaw_rad)
        return tuple(fw.controller.update(nav, sp, dt_s))
