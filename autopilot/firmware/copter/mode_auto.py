"""Copter AUTO: fly the stored mission (ArduPilot ArduCopter/mode_auto.cpp).

- Entering: refused without a mission ("no mission"), and armed on the ground unless the mission
  starts with a takeoff ("Auto: Missing Takeoff Cmd"); arming in AUTO needs AUTO_OPTIONS bit 0. The
  vehicle holds where it is until the first command starts.
- NAV_TAKEOFF: climb to param7 (at least 1 m above the ground) at WPNAV_SPEED_UP; on the ground it waits,
  as ArduCopter does for the pilot's throttle, until MISSION_START (or AUTO_OPTIONS bit 1) lets it go.
- NAV_WAYPOINT: fly there at WPNAV_SPEED (DO_CHANGE_SPEED changes it); zero latitude/longitude or altitude
  keep the current ones; reached when the moving reference has arrived and the vehicle is within
  WPNAV_RADIUS (AC_WPNav), then param1 seconds of hold ("Reached command #N"). With a waypoint or loiter
  next and no hold, the reference flies through at the corner's speed instead of stopping
  (``set_next_wp``). The nose follows the track (WP_YAW_BEHAVIOR's default).
- NAV_LOITER_UNLIM / NAV_LOITER_TIME (param1 s) / NAV_LOITER_TURNS (param1 turns of radius |param3|,
  CIRCLE_RADIUS if 0, counter-clockwise when param3 < 0): there, hold or circle.
- NAV_LAND: (fly over the given position, then) land at LAND_SPEED and disarm; the mission stays on it.
- NAV_RETURN_TO_LAUNCH: RTL within AUTO (climb to RTL_ALT, home, land); done once landed.
- The end: in the air, loiter in AUTO; on the ground, disarm.
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.firmware.auto import AutoMode
from autopilot.firmware.base import NavOutput
from autopilot.firmware.copter.mode_land import run_landing
from autopilot.mission.items import MissionItem
from autopilot.nav import NavState
from autopilot.pid import wrap_pi

if TYPE_CHECKING:
    from autopilot.firmware.copter import CopterFirmware

_C = mavlink
AUTO_OPTION_ALLOW_ARMING = 1  # AUTO_OPTIONS bits (ModeAuto::Option)
AUTO_OPTION_TAKEOFF_WITHOUT_THROTTLE = 2
TAKEOFF_MIN_CLIMB_M = 1.0  # ModeAuto::takeoff_start: at least 1 m above a vehicle on the ground
YAW_MIN_LEG_M = 1.0  # shorter legs keep the heading
_FLY_THROUGH = frozenset({_C.MAV_CMD_NAV_WAYPOINT, _C.MAV_CMD_NAV_LOITER_UNLIM, _C.MAV_CMD_NAV_LOITER_TIME})


class ModeAuto(AutoMode):
    fw: CopterFirmware
    runs_on_ground = True

    def __init__(self, fw: CopterFirmware, number: IntEnum) -> None:
        super().__init__(fw, number)
        self.submode = "loiter"  # "takeoff", "wp", "land", "rtl", "circle"
        self.end_speed = 0.0  # the reference's speed at the destination (fly-through corner)
        self.loiter_s = 0.0
        self.loiter_start_s: float | None = None
        self.land_after_wp = False  # NAV_LAND with a position: fly there first
        self.circle: tuple[float, float, float, int, float] | None = None  # centre n, e, radius, dir, turns
        self.circle_angle = 0.0  # swept so far [rad]
        self.circle_theta = 0.0  # where the reference is on the circle [rad]
        self.circle_rate = 0.0  # [rad/s]
        self.circles_done = -1
        self.takeoff_down = 0.0  # the takeoff's target (NED down)

    @property
    def allows_arming(self) -> bool:  # type: ignore[override]
        return bool(int(self.fw.params.get("AUTO_OPTIONS")) & AUTO_OPTION_ALLOW_ARMING)

    # ---------------------------------------------------------------- switching
    def refusal(self) -> str:
        reason = super().refusal()
        if reason:
            return reason
        fw = self.fw
        restart = bool(fw.params.get("MIS_RESTART"))
        if fw.armed and not fw.flying and not self.executor.starts_with_takeoff(restart):
            fw.say("Auto: Missing Takeoff Cmd", mavlink.MAV_SEVERITY_CRITICAL)
            return "Missing Takeoff Cmd"
        return ""

    def enter(self) -> None:
        super().enter()
        self.hold_here()

    def hold_here(self) -> None:
        """ModeAuto::loiter_start: hold at the stopping point: where the reference is if it is at rest
        (a waypoint just reached), else where the vehicle can stop."""
        fw = self.fw
        self.submode = "loiter"
        self.end_speed = 0.0
        if not fw.flying:
            return
        ref = fw.reference
        if ref.speed_h_mps < 1e-3:
            ref.goal = (ref.point[0], ref.point[1], ref.goal[2])
        else:
            fw.brake_to_stop()

    # ---------------------------------------------------------------- running
    def update(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        fw = self.fw
        self.run_mission()
        if not fw.flying:
            return fw.idle_outputs()  # waiting for the takeoff to be allowed (the firmware idles)
        if self.submode == "rtl":
            out = fw.modes[fw.rtl_mode].update(nav, dt_s)
            if not fw.armed:
                self.run_mission()  # landed: RTL is done (verify_RTL), the mission may complete
            return out
        if self.submode == "land":
            return run_landing(fw, nav, dt_s)
        if self.submode == "circle" and self.circle is not None and self.loiter_start_s is not None:
            return self._circle(nav, dt_s)
        return self._fly(nav, dt_s)

    def _fly(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        fw = self.fw
        ref = fw.reference
        ref.velocity = None
        ref.move(
            dt_s,
            fw.params.get("WPNAV_ACCEL"),
            fw.wp_speed_mps,
            fw.speed_up_mps,
            fw.speed_dn_mps,
            self.end_speed if self.submode == "wp" else 0.0,
        )
        if fw.taking_off and nav.altitude_m >= 0.95 * -ref.goal[2]:
            fw.taking_off = False
        goal, r = ref.goal, ref.point
        dn, de = goal[0] - nav.north_m, goal[1] - nav.east_m
        fw.nav_output = NavOutput(ref.yaw_rad, math.atan2(de, dn), math.hypot(dn, de), nav.down_m - goal[2])
        sp = fw.setpoints.make(north_m=r[0], east_m=r[1], down_m=r[2], yaw_rad=ref.yaw_rad)
        return tuple(fw.controller.update(nav, sp, dt_s))

    def _circle(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        """AC_Circle in short: the reference runs round the centre at up to WPNAV_SPEED, speeding up at
        WPNAV_ACCEL, the nose toward the centre."""
        fw = self.fw
        cn, ce, radius, direction, _turns = self.circle  # type: ignore[misc]
        params = fw.params
        rate_max = fw.wp_speed_mps / radius
        self.circle_rate = min(rate_max, self.circle_rate + params.get("WPNAV_ACCEL") / radius * dt_s)
        step = direction * self.circle_rate * dt_s
        self.circle_theta += step
        self.circle_angle += abs(step)
        ref = fw.reference
        pn = cn + radius * math.cos(self.circle_theta)
        pe = ce + radius * math.sin(self.circle_theta)
        ref.point = [pn, pe, ref.goal[2]]
        ref.goal = (pn, pe, ref.goal[2])
        ref.yaw_rad = wrap_pi(self.circle_theta + math.pi)
        fw.nav_output = NavOutput(ref.yaw_rad, ref.yaw_rad, 0.0, nav.down_m - ref.goal[2])
        sp = fw.setpoints.make(north_m=pn, east_m=pe, down_m=ref.goal[2], yaw_rad=ref.yaw_rad)
        return tuple(fw.controller.update(nav, sp, dt_s))

    def distance_to_destination(self) -> float:
        n = self.fw.nav
        if n is None:
            return math.inf
        g = self.fw.reference.goal
        return math.hypot(g[0] - n.north_m, g[1] - n.east_m)

    # ---------------------------------------------------------------- NAV commands
    def start_nav(self, item: MissionItem) -> bool:
        fw = self.fw
        cmd = item.command
        self.loiter_start_s = None
        self.land_after_wp = False
        if cmd == _C.MAV_CMD_NAV_TAKEOFF:
            return self._start_takeoff(item)
        if cmd == _C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self.submode = "rtl"
            fw.modes[fw.rtl_mode].enter()
            return True
        if cmd == _C.MAV_CMD_NAV_LAND:
            if item.x != 0 or item.y != 0:
                n, e, _ = fw.missions.position_of(item)
                self._go(n, e, fw.here3()[2], end_speed=0.0)
                self.land_after_wp = True
            else:
                self._start_landing()
            return True
        if cmd not in (
            _C.MAV_CMD_NAV_WAYPOINT,
            _C.MAV_CMD_NAV_SPLINE_WAYPOINT,
            _C.MAV_CMD_NAV_LOITER_UNLIM,
            _C.MAV_CMD_NAV_LOITER_TIME,
            _C.MAV_CMD_NAV_LOITER_TURNS,
        ):
            return False
        n, e, d = fw.missions.position_of(item)
        if cmd == _C.MAV_CMD_NAV_LOITER_TURNS:
            return self._start_circle(item, n, e, d)
        self.loiter_s = max(item.param1, 0.0) if cmd != _C.MAV_CMD_NAV_LOITER_UNLIM else 0.0
        self._go(n, e, d, end_speed=self._corner_speed(item, (n, e)))
        return True

    def _go(self, north: float, east: float, down: float, *, end_speed: float) -> None:
        ref = self.fw.reference
        start = ref.goal if self.submode == "wp" else (ref.point[0], ref.point[1], ref.point[2])
        leg = math.hypot(north - start[0], east - start[1])
        if leg >= YAW_MIN_LEG_M:
            ref.yaw_rad = math.atan2(east - start[1], north - start[0])  # nose along the track
        ref.goal = (north, east, down)
        self.submode = "wp"
        self.end_speed = end_speed

    def _corner_speed(self, item: MissionItem, dest: tuple[float, float]) -> float:
        """The speed to pass ``dest`` at: 0 (stop) unless the next NAV command is flown through
        (ModeAuto::set_next_wp), then WPNAV_SPEED scaled by the cosine of the turn there."""
        if item.param1 > 0 and item.command == _C.MAV_CMD_NAV_WAYPOINT:
            return 0.0
        if item.command != _C.MAV_CMD_NAV_WAYPOINT:
            return 0.0
        nxt = self.executor.next_nav(item.seq + 1)  # AP_Mission::get_next_nav_cmd
        if nxt is None or nxt.command not in _FLY_THROUGH:
            return 0.0
        fw = self.fw
        nn, ne, _ = fw.missions.position_of(nxt)
        g = fw.reference.goal if self.submode == "wp" else tuple(fw.reference.point)
        a_n, a_e = dest[0] - g[0], dest[1] - g[1]
        b_n, b_e = nn - dest[0], ne - dest[1]
        la, lb = math.hypot(a_n, a_e), math.hypot(b_n, b_e)
        if la < 1e-6 or lb < 1e-6:
            return 0.0
        cos_turn = (a_n * b_n + a_e * b_e) / (la * lb)
        return fw.wp_speed_mps * max(0.0, cos_turn)

    def _start_takeoff(self, item: MissionItem) -> bool:
        fw = self.fw
        _, _, down = fw.missions.position_of(item) if item.z != 0 else fw.here3()
        here = fw.here3()
        if not fw.flying:
            down = min(down, here[2] - TAKEOFF_MIN_CLIMB_M)
        down = min(down, here[2])  # a takeoff never descends
        self.submode = "takeoff"
        self.takeoff_down = down
        self._try_lift_off()
        return True

    def _try_lift_off(self) -> None:
        """On the ground, the takeoff starts once allowed (ArduCopter's auto_armed)."""
        fw = self.fw
        if int(fw.params.get("AUTO_OPTIONS")) & AUTO_OPTION_TAKEOFF_WITHOUT_THROTTLE:
            fw.auto_armed = True
        ref = fw.reference
        if not fw.flying:
            if not (fw.armed and fw.auto_armed):
                return
            ref.hold(fw.nav)
            fw.flying = fw.taking_off = True
        ref.goal = (ref.point[0], ref.point[1], self.takeoff_down)

    def _start_landing(self) -> None:
        fw = self.fw
        self.submode = "land"
        fw.landing = True
        fw.landed_for_s = 0.0

    def _start_circle(self, item: MissionItem, n: float, e: float, d: float) -> bool:
        fw = self.fw
        radius = abs(item.param3) or fw.params.get("CIRCLE_RADIUS")
        direction = -1 if item.param3 < 0 else 1
        here = fw.here3()
        theta = math.atan2(here[1] - e, here[0] - n) if math.hypot(here[0] - n, here[1] - e) > 0.1 else 0.0
        self.circle = (n, e, radius, direction, max(item.param1, 0.0))
        self.circle_theta, self.circle_angle, self.circle_rate, self.circles_done = theta, 0.0, 0.0, -1
        self._go(n + radius * math.cos(theta), e + radius * math.sin(theta), d, end_speed=0.0)
        self.submode = "circle_edge"
        return True

    def verify_nav(self, item: MissionItem) -> bool:
        fw = self.fw
        cmd = item.command
        if cmd == _C.MAV_CMD_NAV_TAKEOFF:
            if not fw.flying:
                self._try_lift_off()
                return False
            return fw.reference.reached() and not fw.taking_off
        if cmd == _C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return not fw.armed
        if cmd == _C.MAV_CMD_NAV_LAND:
            if self.land_after_wp and self._reached_wp():
                self.land_after_wp = False
                self._start_landing()
            return False  # the landing disarms; ArduCopter's mission stays on NAV_LAND
        if cmd == _C.MAV_CMD_NAV_LOITER_TURNS:
            return self._verify_circle()
        if not self._reached_wp():
            return False
        if cmd == _C.MAV_CMD_NAV_LOITER_UNLIM:
            return False
        if self.loiter_start_s is None:
            self.loiter_start_s = fw.time_s
        if fw.time_s - self.loiter_start_s >= self.loiter_s:
            fw.say(f"Reached command #{item.seq}")
            return True
        return False

    def _reached_wp(self) -> bool:
        """AC_WPNav: the reference has arrived and, unless flown through, the vehicle is within
        WPNAV_RADIUS."""
        fw = self.fw
        if self.submode not in ("wp", "circle_edge") or not fw.reference.reached():
            return False
        return self.end_speed > 0.0 or self.distance_to_destination() <= fw.params.get("WPNAV_RADIUS")

    def _verify_circle(self) -> bool:
        fw = self.fw
        if self.submode == "circle_edge":
            if self._reached_wp():
                self.submode = "circle"
                self.loiter_start_s = fw.time_s
            return False
        assert self.circle is not None
        turns = self.circle[4]
        done = int(self.circle_angle / (2.0 * math.pi))
        if done != self.circles_done:
            self.circles_done = done
            if done < turns:
                fw.say(f"Mission: starting circle {done + 1}/{int(math.ceil(turns))}")
        return self.circle_angle >= turns * 2.0 * math.pi

    def exit_mission(self) -> None:
        fw = self.fw
        if fw.flying:
            self.hold_here()  # loiter in AUTO
        elif fw.armed:
            fw.do_disarm("Disarming motors")
