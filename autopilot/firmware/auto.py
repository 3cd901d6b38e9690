"""What Rover's and Copter's AUTO share: running the mission's commands for the executor.

``AutoMode`` is a ``Mode`` and the ``CommandRunner`` of ``autopilot.mission.executor``: the executor
picks the command, the mode starts and verifies it. The DO and CONDITION commands are the same for
both families (ArduPilot's Rover/mode_auto.cpp and ArduCopter/mode_auto.cpp agree on them):
DO_CHANGE_SPEED ("speed: X m/s"), DO_SET_HOME (param1 = 1: here), CONDITION_DELAY (param1 s),
CONDITION_DISTANCE (within param1 m of the destination); NAV_DELAY waits param1 seconds ("Delaying N
sec"). A family's AUTO adds its NAV commands (``start_nav`` / ``verify_nav``) and what happens at the
end (``exit_mission``). Every completed command is reported with MISSION_ITEM_REACHED
(``verify_command_callback`` in both ArduPilot vehicles).

Entering AUTO: the mission starts (MIS_RESTART = 1) or resumes where it stopped (0, the default) on the
first update, as ArduPilot waits for an EKF origin; leaving AUTO stops it. A mission replaced while it
runs restarts the current command ("Auto mission changed, restarted command").
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.firmware.commands import SPEED_MAX
from autopilot.firmware.mode import Mode
from autopilot.geodetic import ned_to_geodetic
from autopilot.mission.executor import MissionState, is_nav
from autopilot.mission.items import MissionItem
from autopilot.parameters import INT8, ParamSpec

if TYPE_CHECKING:
    from autopilot.firmware.base import Firmware

_C = mavlink
# AP_Mission::Mission_Command::type() names, for the "Mission: N <type>" text each command starts with.
COMMAND_NAMES = {
    _C.MAV_CMD_NAV_WAYPOINT: "WP",
    _C.MAV_CMD_NAV_SPLINE_WAYPOINT: "SplineWP",
    _C.MAV_CMD_NAV_LOITER_UNLIM: "LoitUnlim",
    _C.MAV_CMD_NAV_LOITER_TURNS: "LoitTurns",
    _C.MAV_CMD_NAV_LOITER_TIME: "LoitTime",
    _C.MAV_CMD_NAV_RETURN_TO_LAUNCH: "RTL",
    _C.MAV_CMD_NAV_LAND: "Land",
    _C.MAV_CMD_NAV_TAKEOFF: "Takeoff",
    _C.MAV_CMD_NAV_DELAY: "Delay",
    _C.MAV_CMD_CONDITION_DELAY: "CondDelay",
    _C.MAV_CMD_CONDITION_DISTANCE: "CondDist",
    _C.MAV_CMD_DO_CHANGE_SPEED: "ChangeSpeed",
    _C.MAV_CMD_DO_SET_HOME: "SetHome",
}


def mission_param_specs() -> list[ParamSpec]:
    return [
        ParamSpec("MIS_RESTART", 0, 0, 1, ptype=INT8, description="AUTO: 0 resume, 1 restart the mission"),
    ]


class AutoMode(Mode):
    """AUTO: flies the stored mission. Subclasses fly the NAV commands."""

    is_autopilot = True

    def __init__(self, fw: Firmware, number: IntEnum) -> None:
        super().__init__(fw, number)
        self.waiting_to_start = False
        self.condition_start_s = 0.0
        self.condition_value = 0.0  # CONDITION_DELAY seconds or CONDITION_DISTANCE metres
        self.delay_start_s = 0.0  # NAV_DELAY
        self.delay_s = 0.0

    @property
    def executor(self):  # noqa: ANN201 - autopilot.mission.executor.MissionExecutor
        return self.fw.missions.executor

    # ---------------------------------------------------------------- switching
    def refusal(self) -> str:
        reason = super().refusal()
        if reason:
            return reason
        if not self.fw.missions.present:
            return "no mission"
        return ""

    def enter(self) -> None:
        self.waiting_to_start = True

    def exit(self) -> None:
        if self.executor.state == MissionState.RUNNING:
            self.executor.stop()

    def mission_changed(self) -> None:
        if self.fw.flight_mode is not self or self.executor.state != MissionState.RUNNING:
            return
        if self.executor.restart_current_nav(self):
            self.fw.say("Auto mission changed, restarted command", mavlink.MAV_SEVERITY_CRITICAL)
        else:
            self.fw.say("Auto mission changed but failed to restart command", mavlink.MAV_SEVERITY_CRITICAL)

    def run_mission(self) -> None:
        """Start (on the first update after entering) or advance the mission."""
        ex = self.executor
        if self.waiting_to_start:
            self.waiting_to_start = False
            ex.start_or_resume(self, restart=bool(self.fw.params.get("MIS_RESTART")))
        else:
            ex.update(self)
        if ex.notes:
            notes, ex.notes = ex.notes, []
            for text in notes:
                self.fw.say(text)

    # ---------------------------------------------------------------- CommandRunner
    def start_command(self, item: MissionItem) -> bool:
        name = COMMAND_NAMES.get(item.command, str(item.command))
        self.fw.say(f"Mission: {item.seq} {name}")
        if is_nav(item):
            if item.command == mavlink.MAV_CMD_NAV_DELAY:
                return self.start_delay(item)
            return self.start_nav(item)
        return self.start_do(item)

    def verify_command(self, item: MissionItem) -> bool:
        if is_nav(item):
            done = self.verify_delay() if item.command == mavlink.MAV_CMD_NAV_DELAY else self.verify_nav(item)
        else:
            done = self.verify_do(item)
        if done:
            self.fw.missions.item_reached(item.seq)
        return done

    def mission_complete(self) -> None:
        self.exit_mission()

    # ---------------------------------------------------------------- DO / CONDITION commands
    def start_do(self, item: MissionItem) -> bool:
        fw = self.fw
        cmd = item.command
        if cmd == mavlink.MAV_CMD_DO_CHANGE_SPEED:
            self.change_speed(int(item.param1), item.param2)
        elif cmd == mavlink.MAV_CMD_DO_SET_HOME:
            if item.param1 == 1 or (item.x == 0 and item.y == 0 and item.z == 0):
                fw.set_home_here()
            else:
                n, e, d = fw.missions.position_of(item)
                fw.set_home(*ned_to_geodetic(fw.home, n, e, d))
        elif cmd == mavlink.MAV_CMD_CONDITION_DELAY:
            self.condition_start_s = fw.time_s
            self.condition_value = max(item.param1, 0.0)
        elif cmd == mavlink.MAV_CMD_CONDITION_DISTANCE:
            self.condition_value = max(item.param1, 0.0)
        else:
            return False
        return True

    def verify_do(self, item: MissionItem) -> bool:
        cmd = item.command
        if cmd == mavlink.MAV_CMD_CONDITION_DELAY:
            return self.fw.time_s - self.condition_start_s > self.condition_value
        if cmd == mavlink.MAV_CMD_CONDITION_DISTANCE:
            return self.distance_to_destination() < self.condition_value
        if cmd not in (mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_CMD_DO_SET_HOME):
            # Rover's verify_command: an unknown command is passed over with a warning.
            self.fw.say(f"Skipping invalid cmd #{cmd}", mavlink.MAV_SEVERITY_WARNING)
        return True

    def change_speed(self, speed_type: int, speed_mps: float) -> None:
        """DO_CHANGE_SPEED in a mission: a ground (or air) speed above 0 becomes the waypoint speed."""
        if not (math.isfinite(speed_mps) and speed_mps > 0):
            return
        if speed_type in (mavlink.SPEED_TYPE_CLIMB_SPEED, mavlink.SPEED_TYPE_DESCENT_SPEED):
            self.fw.change_vertical_speed(speed_type, speed_mps)
            return
        self.fw.speed_override_mps = min(speed_mps, self.fw.params.get(SPEED_MAX))
        self.fw.say(f"speed: {speed_mps:.1f} m/s")

    # ---------------------------------------------------------------- NAV_DELAY
    def start_delay(self, item: MissionItem) -> bool:
        """NAV_DELAY: param1 seconds (a time of day, param1 < 0, is not kept by this SITL: no wait)."""
        self.delay_start_s = self.fw.time_s
        self.delay_s = max(item.param1, 0.0)
        self.fw.say(f"Delaying {int(self.delay_s)} sec")
        self.hold_here()
        return True

    def verify_delay(self) -> bool:
        return self.fw.time_s - self.delay_start_s > self.delay_s

    # ---------------------------------------------------------------- family hooks
    def start_nav(self, item: MissionItem) -> bool:
        raise NotImplementedError

    def verify_nav(self, item: MissionItem) -> bool:
        raise NotImplementedError

    def exit_mission(self) -> None:
        raise NotImplementedError

    def hold_here(self) -> None:
        """Stay where the vehicle is (boats loiter, copters brake and hover)."""
        raise NotImplementedError

    def distance_to_destination(self) -> float:
        return math.inf
