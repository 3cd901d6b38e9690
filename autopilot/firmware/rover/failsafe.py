"""Rover's failsafes (Rover/failsafe.cpp, radio.cpp, Rover.cpp, fence.cpp; docs/reference/ardupilot.md
§11): the radio and GCS events share ``failsafe_trigger``, which acts once an event has lasted
FS_TIMEOUT, not in RTL, nor in HOLD unless FS_OPTIONS bit 0, with FS_ACTION, or carries on in AUTO
when FS_THR_ENABLE / FS_GCS_ENABLE is 2. The battery and the fence have their own actions.
"""

from __future__ import annotations

from enum import IntEnum
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.battery import BattFailsafe
from autopilot.fence import GIVE_UP_DISTANCE_M
from autopilot.firmware.failsafe import Failsafes

if TYPE_CHECKING:
    from autopilot.firmware.rover import RoverFirmware

EVENT_THROTTLE, EVENT_GCS = 1, 4  # FAILSAFE_EVENT_THROTTLE, FAILSAFE_EVENT_GCS
RC_LOST_S = 0.5  # radio_failsafe_check: no valid RC for this long is a failure
ENABLED_CONTINUE_MISSION = 2  # FS_THR_ENABLE / FS_GCS_ENABLE: carry on in AUTO
OPTION_ACTIVE_IN_HOLD = 1  # FS_OPTIONS bit 0
FS_EKF_DISABLE, FS_EKF_HOLD = 0, 1  # FS_EKF_ACTION (2: report only)


class FailsafeAction(IntEnum):
    """Rover's FailsafeAction (FS_ACTION, BATT_FS_*_ACT, FENCE_ACTION)."""

    NONE = 0
    RTL = 1
    HOLD = 2
    SMARTRTL = 3
    SMARTRTL_HOLD = 4
    TERMINATE = 5
    LOITER_HOLD = 6


class RoverFailsafes(Failsafes):
    fw: RoverFirmware

    def __init__(self, fw: RoverFirmware) -> None:
        super().__init__(fw)
        self.bits = 0
        self.triggered = 0
        self.start_s = 0.0

    @property
    def any_triggered(self) -> bool:
        return self.triggered != 0 or self.ekf or self.fw.battery.failsafe != BattFailsafe.NONE

    def ekf_enabled(self) -> bool:
        return self.fw.params.get("FS_EKF_ACTION") != FS_EKF_DISABLE

    def ekf_event(self, on: bool) -> None:
        """Rover::failsafe_ekf_event / failsafe_ekf_off_event: HOLD from a mode that needs a position
        (FS_EKF_ACTION 1), or only the report (2)."""
        fw = self.fw
        if not on:
            fw.say("EKF failsafe cleared")
            return
        fw.say("EKF failsafe", mavlink.MAV_SEVERITY_CRITICAL)
        if fw.flight_mode.requires_position and fw.params.get("FS_EKF_ACTION") == FS_EKF_HOLD:
            fw.set_mode(fw.hold_mode)

    def radio_check(self, now_s: float, new_frame: bool) -> None:
        fw = self.fw
        if fw.params.get("FS_THR_ENABLE") == 0:
            return
        throttle = fw.rc.pwm[fw.rc.channel("RCMAP_THROTTLE") - 1]
        failed = throttle < fw.params.get("FS_THR_VALUE") or now_s - fw.rc.last_frame_s > RC_LOST_S
        self.radio = failed
        self.trigger(EVENT_THROTTLE, "Radio", failed, now_s)

    def gcs_check(self, now_s: float) -> None:
        if self.fw.params.get("FS_GCS_ENABLE") == 0 or self.gcs_last_seen_s is None:
            self.gcs = False
            return
        failed = now_s - self.gcs_last_seen_s >= self.fw.params.get("FS_GCS_TIMEOUT")
        self.gcs = failed
        self.trigger(EVENT_GCS, "GCS", failed, now_s)

    def trigger(self, event: int, name: str, on: bool, now_s: float) -> None:
        """Rover::failsafe_trigger."""
        fw = self.fw
        old = self.bits
        self.bits = self.bits | event if on else self.bits & ~event
        if old == 0 and self.bits != 0:
            self.start_s = now_s
        if self.triggered != 0 and self.bits == 0:
            fw.say(f"{name} Failsafe Cleared")
        self.triggered &= self.bits
        mode = fw.mode
        in_hold_ok = mode != fw.hold_mode or int(fw.params.get("FS_OPTIONS")) & OPTION_ACTIVE_IN_HOLD
        if (
            self.triggered == 0
            and self.bits != 0
            and now_s - self.start_s > fw.params.get("FS_TIMEOUT")
            and mode != fw.rtl_mode
            and in_hold_ok
        ):
            self.triggered = self.bits
            fw.say(f"{name} Failsafe", mavlink.MAV_SEVERITY_WARNING)
            fw.rc.clear_overrides()
            enable = "FS_THR_ENABLE" if event == EVENT_THROTTLE else "FS_GCS_ENABLE"
            if mode == fw.auto_mode and fw.params.get(enable) == ENABLED_CONTINUE_MISSION:
                fw.say("Failsafe - Continuing Auto Mode", mavlink.MAV_SEVERITY_WARNING)
            else:
                self.act(int(fw.params.get("FS_ACTION")))

    def act(self, action: int) -> None:
        """The FailsafeAction switch of failsafe_trigger / handle_battery_failsafe (no SmartRTL here:
        it falls through to RTL as when SmartRTL cannot be entered)."""
        fw = self.fw
        if action == FailsafeAction.NONE:
            return
        if action == FailsafeAction.TERMINATE:
            fw.do_disarm("Throttle disarmed")
            return
        ok = mavlink.MAV_RESULT_ACCEPTED
        if action == FailsafeAction.LOITER_HOLD and fw.set_mode(fw.loiter_mode) == ok:
            return
        if action in (FailsafeAction.RTL, FailsafeAction.SMARTRTL) and fw.set_mode(fw.rtl_mode) == ok:
            return
        fw.set_mode(fw.hold_mode)

    def battery_event(self, level: BattFailsafe, action: int) -> None:
        self.act(action)  # Rover::handle_battery_failsafe

    def fence_breached(self, new: int, distance_m: float) -> None:
        """Rover::fence_check: FENCE_ACTION within 100 m of the fence, else HOLD."""
        fw = self.fw
        action = int(fw.params.get("FENCE_ACTION"))
        if action == FailsafeAction.NONE:
            return
        fw.say(f"{fw.fence.names(new)} breached", mavlink.MAV_SEVERITY_NOTICE)
        if distance_m > GIVE_UP_DISTANCE_M:
            fw.set_mode(fw.hold_mode)
        elif action == FailsafeAction.SMARTRTL_HOLD:
            fw.set_mode(fw.hold_mode)
        else:
            self.act(action)
