"""Copter GUIDED: takeoff, then position, velocity, climb-rate, yaw or yaw-rate targets.

Targets are refused until the vehicle has taken off (MAV_CMD_NAV_TAKEOFF, in this mode). Entering
the mode, and a velocity target timing out after GUID_TIMEOUT, brake at WPNAV_ACCEL and hold; a
position target persists. Velocity targets are slewed at WPNAV_ACCEL and clamped to CS_SPEED_MAX.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.firmware.base import SPEED_MAX, NavOutput
from autopilot.firmware.copter import attitude
from autopilot.firmware.mode import Mode
from autopilot.firmware.setpoints import GuidedTarget
from autopilot.nav import NavState
from autopilot.pid import wrap_pi

if TYPE_CHECKING:
    from autopilot.firmware.copter import CopterFirmware


class ModeGuided(Mode):
    fw: CopterFirmware
    is_autopilot = True
    in_guided_mode = True

    def enter(self) -> None:
        self.fw.brake_to_stop()  # no target yet: stop at WPNAV_ACCEL and hold

    def target_refusal(self, target: GuidedTarget) -> str:
        if not (self.fw.armed and self.fw.flying):
            return "take off first"
        return ""

    def set_target(self, target: GuidedTarget) -> None:
        fw = self.fw
        fw.taking_off = False
        fw.attitude_sp = None  # a position or velocity target replaces an attitude target
        ref = fw.reference
        assert fw.nav is not None
        if target.has_position:
            down = target.down_m if target.down_m is not None else ref.goal[2]
            ref.goal = (target.north_m, target.east_m, down)  # type: ignore[assignment]
        elif target.down_m is not None:
            ref.goal = (ref.point[0], ref.point[1], target.down_m)
        if target.yaw_rad is not None:
            ref.yaw_rad = target.yaw_rad

    def guided_timeout(self) -> None:
        fw = self.fw
        timeout = fw.params.get("GUID_TIMEOUT")
        fw.say(f"Guided: target not received last {timeout:g} secs, stopping", mavlink.MAV_SEVERITY_WARNING)
        fw.target = None
        fw.reference.hold(fw.nav)
        fw.brake_to_stop()

    def update(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        if self.fw.attitude_sp is not None:
            return attitude.run(self.fw, self.fw.attitude_sp, nav, dt_s)
        t = self.fw.target
        if (
            t is not None
            and not t.has_position
            and (t.has_velocity or t.yaw_rate_radps is not None or t.vd_mps is not None)
        ):
            return self._velocity_control(nav, t, dt_s)
        return self.fw.fly_to_goal(nav, dt_s)

    def _velocity_control(self, nav: NavState, t: GuidedTarget, dt_s: float) -> tuple[float, ...]:
        fw = self.fw
        params = fw.params
        ref = fw.reference
        vn, ve = (t.vn_mps or 0.0), (t.ve_mps or 0.0)
        speed = math.hypot(vn, ve)
        vmax = params.get(SPEED_MAX)
        if speed > vmax:
            vn, ve = vn * vmax / speed, ve * vmax / speed
        # Velocity steps are slewed at WPNAV_ACCEL (as ArduPilot's guided velocity shaping), so a
        # step in the command does not kick the attitude loops.
        if ref.velocity is None:
            ref.velocity = (nav.vn_mps, nav.ve_mps)
        dvn, dve = vn - ref.velocity[0], ve - ref.velocity[1]
        dv = math.hypot(dvn, dve)
        max_dv = params.get("WPNAV_ACCEL") * dt_s
        if dv > max_dv:
            vn, ve = ref.velocity[0] + dvn * max_dv / dv, ref.velocity[1] + dve * max_dv / dv
        ref.velocity = (vn, ve)
        if t.yaw_rate_radps is not None:
            ref.yaw_rad = wrap_pi(ref.yaw_rad + t.yaw_rate_radps * dt_s)
        elif t.yaw_rad is not None:
            ref.yaw_rad = t.yaw_rad
        # The horizontal reference follows the vehicle so a later position target starts smoothly.
        ref.point[0], ref.point[1] = nav.north_m, nav.east_m
        ref.goal = (nav.north_m, nav.east_m, ref.goal[2])
        ref.speed_h_mps = nav.ground_speed_mps
        fw.nav_output = NavOutput(ref.yaw_rad, math.atan2(ve, vn), 0.0, 0.0, speed - nav.ground_speed_mps)
        if t.vd_mps is not None:
            vd = max(-params.get("WPNAV_SPEED_UP"), min(params.get("WPNAV_SPEED_DN"), t.vd_mps))
            ref.point = [nav.north_m, nav.east_m, nav.down_m]
            ref.goal = (nav.north_m, nav.east_m, nav.down_m)
            sp = fw.setpoints.make(vn_mps=vn, ve_mps=ve, vd_mps=vd, yaw_rad=ref.yaw_rad)
        else:
            ref.move(dt_s, params.get("WPNAV_ACCEL"), 0.0, params.get("WPNAV_SPEED_UP"),
                     params.get("WPNAV_SPEED_DN"))
            sp = fw.setpoints.make(vn_mps=vn, ve_mps=ve, down_m=ref.point[2], yaw_rad=ref.yaw_rad)
        return tuple(fw.controller.update(nav, sp, dt_s))
