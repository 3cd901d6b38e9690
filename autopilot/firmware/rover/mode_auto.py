"""Rover AUTO for the boat: fly the stored mission (ArduPilot Rover/mode_auto.cpp).

- Entering: the boat loiters where it is until the mission's first command starts (a boat loiters
  where a car would stop); refused without a mission ("no mission").
- NAV_WAYPOINT: follow the track from the previous waypoint at WP_SPEED (or DO_CHANGE_SPEED's speed);
  reached within WP_RADIUS or once past it ("Reached waypoint #N"); param1 > 0 holds there that many
  seconds ("... Loiter for N seconds"). With another NAV command after it and no hold, the boat does not
  stop (AR_WPNav's "fast waypoint"); otherwise it slows down toward the waypoint and, being a boat, keeps
  station there (``start_loiter``).
- NAV_LOITER_UNLIM: go there and keep station for ever; NAV_LOITER_TIME: ... for param1 s ("Finished
  active loiter"); NAV_RETURN_TO_LAUNCH: go home and keep station (done when there).
- NAV_TAKEOFF, NAV_LAND, NAV_LOITER_TURNS: a rover has none; passed over as ArduPilot's
  ``start_command`` does.
- The end ("Mission Complete"): MIS_DONE_BEHAVE 0 = stop (the boat brakes, then drifts), 1 = loiter,
  2 = acro (this boat has no ACRO: stop), 3 = MANUAL.
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.firmware.auto import AutoMode
from autopilot.firmware.base import NavOutput
from autopilot.firmware.rover.wpnav import l1_distance_m, track_step
from autopilot.firmware.setpoints import GuidedTarget
from autopilot.mission.items import MissionItem
from autopilot.nav import NavState
from autopilot.parameters import PROJECT_PREFIX
from autopilot.pid import wrap_pi

if TYPE_CHECKING:
    from autopilot.firmware.rover import RoverFirmware

_STOPPED_MPS = 0.05
_WP = mavlink.MAV_CMD_NAV_WAYPOINT
_SPLINE = mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT
_LOITER_UNLIM = mavlink.MAV_CMD_NAV_LOITER_UNLIM
_LOITER_TIME = mavlink.MAV_CMD_NAV_LOITER_TIME
_RTL = mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH
DONE_HOLD, DONE_LOITER, DONE_ACRO, DONE_MANUAL = 0, 1, 2, 3  # MIS_DONE_BEHAVE
NAV_SPEED_K = f"{PROJECT_PREFIX}NAV_SPEED_K"


class ModeAuto(AutoMode):
    fw: RoverFirmware
    allows_arming = False

    def __init__(self, fw: RoverFirmware, number: IntEnum) -> None:
        super().__init__(fw, number)
        self.submode = "loiter"  # "wp", "loiter", "rtl", "stop"
        self.origin: tuple[float, float] = (0.0, 0.0)
        self.dest: tuple[float, float] = (0.0, 0.0)
        self.fast = False  # another NAV command follows: pass the waypoint without stopping
        self.reached = False
        self.previously_reached = False
        self.leg_done = False  # the last waypoint leg reached its destination
        self.loiter_s = 0.0  # hold at the waypoint this long
        self.loiter_start_s = 0.0

    # ---------------------------------------------------------------- mode
    def enter(self) -> None:
        super().enter()
        self.leg_done = False
        self.start_loiter()

    def update(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        self.run_mission()
        fw = self.fw
        if self.submode == "wp":
            out = self._navigate(nav, dt_s)
            if self.reached and not self.fast:
                self.start_loiter(self.dest)  # boats keep station at a waypoint they stop at
            return out
        if self.submode in ("loiter", "rtl"):
            out = fw.keep_station(nav, dt_s)
            if self.submode == "rtl" and fw.holding:
                self.reached = True
            return out
        return self._stop(nav, dt_s)

    def position_target(self) -> GuidedTarget | None:
        if self.submode == "wp":
            return GuidedTarget(self.fw.time_s, self.dest[0], self.dest[1])
        return self.fw.hold_target()

    def start_loiter(self, point: tuple[float, float] | None = None) -> None:
        self.submode = "loiter"
        fw = self.fw
        if fw.hold_point != point or point is None:
            fw.holding = False
        fw.hold_point = point if point is not None else fw.here()

    def hold_here(self) -> None:
        self.start_loiter()

    def distance_to_destination(self) -> float:
        n = self.fw.nav
        if n is None:
            return math.inf
        point = self.dest if self.submode == "wp" else self.fw.hold_point or (n.north_m, n.east_m)
        return math.hypot(point[0] - n.north_m, point[1] - n.east_m)

    # ---------------------------------------------------------------- NAV commands
    def start_nav(self, item: MissionItem) -> bool:
        cmd = item.command
        if cmd in (_WP, _SPLINE):
            return self._start_wp(item, always_stop=False)
        if cmd in (_LOITER_UNLIM, _LOITER_TIME):
            return self._start_wp(item, always_stop=True)
        if cmd == _RTL:
            self.submode = "rtl"
            self.reached = self.leg_done = False
            self.fw.holding = False
            self.fw.hold_point = self.fw.home_ned[:2]
            return True
        return False  # NAV_TAKEOFF, NAV_LAND, NAV_LOITER_TURNS: not a rover's

    def _start_wp(self, item: MissionItem, *, always_stop: bool) -> bool:
        fw = self.fw
        n, e, _ = fw.missions.position_of(item)
        # The leg starts at the last waypoint once that was reached, else where the boat is
        # (AR_WPNav::set_desired_location).
        self.origin = self.dest if self.leg_done else fw.here()
        self.leg_done = False
        self.dest = (n, e)
        self.loiter_s = max(item.param1, 0.0) if item.command != _LOITER_UNLIM else 0.0
        if item.command == _WP and self.loiter_s > 0:
            always_stop = True
        nxt = self.executor.next_nav(item.seq + 1)  # AP_Mission::get_next_nav_cmd
        self.fast = not always_stop and nxt is not None
        self.submode = "wp"
        self.reached = self.previously_reached = False
        fw.holding = False
        return True

    def verify_nav(self, item: MissionItem) -> bool:
        cmd = item.command
        if cmd == _RTL:
            return self.reached
        if not self.reached:
            return False
        fw = self.fw
        if not self.previously_reached:
            self.previously_reached = True
            self.loiter_start_s = fw.time_s
            if cmd == _WP and self.loiter_s > 0:
                fw.say(f"Reached waypoint #{item.seq}. Loiter for {int(self.loiter_s)} seconds")
            elif cmd in (_WP, _SPLINE):
                fw.say(f"Reached waypoint #{item.seq}")
        if cmd == _LOITER_UNLIM:
            return False
        done = fw.time_s - self.loiter_start_s >= self.loiter_s
        if done and cmd == _LOITER_TIME:
            fw.say("Finished active loiter", mavlink.MAV_SEVERITY_WARNING)
        return done

    def exit_mission(self) -> None:
        fw = self.fw
        fw.say("Mission Complete", mavlink.MAV_SEVERITY_NOTICE)
        behave = int(fw.params.get("MIS_DONE_BEHAVE"))
        if behave == DONE_LOITER:
            self.start_loiter()
            return
        if behave == DONE_MANUAL and fw.set_mode(fw.manual_mode) == mavlink.MAV_RESULT_ACCEPTED:
            return
        self.submode = "stop"
        self.leg_done = False

    # ---------------------------------------------------------------- flying
    def _navigate(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        fw = self.fw
        params = fw.params
        speed = fw.wp_speed_mps
        radius = params.get("WP_RADIUS")
        l1 = l1_distance_m(params.get("NAVL1_PERIOD"), params.get("NAVL1_DAMPING"), speed, radius)
        step = track_step(self.origin, self.dest, (nav.north_m, nav.east_m), l1)
        if step.dist_to_dest_m <= radius or step.passed:
            self.reached = self.leg_done = True
        if not self.fast:
            # Arrive at rest: slow down over the last metres as station keeping does.
            speed = min(speed, max(0.1, params.get(NAV_SPEED_K) * step.dist_to_dest_m))
        # Turn first, then drive: the speed reference falls with the heading error.
        speed *= max(0.0, math.cos(wrap_pi(step.bearing_rad - nav.yaw_rad)))
        bearing_to_dest = math.atan2(self.dest[1] - nav.east_m, self.dest[0] - nav.north_m)
        fw.nav_output = NavOutput(
            step.bearing_rad, bearing_to_dest, step.dist_to_dest_m, 0.0, speed - nav.ground_speed_mps
        )
        return tuple(fw.controller.update(nav, step.bearing_rad, speed, dt_s))

    def _stop(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        """Rover's stop_vehicle: brake to rest, then thrusters off."""
        fw = self.fw
        if nav.ground_speed_mps > _STOPPED_MPS:
            fw.nav_output = NavOutput(nav.yaw_rad, nav.yaw_rad)
            return tuple(fw.controller.update(nav, nav.yaw_rad, 0.0, dt_s))
        return fw.stop(nav)
