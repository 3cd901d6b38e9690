"""ArduCopter's failsafes (ArduCopter/radio.cpp, events.cpp, fence.cpp; docs/reference/ardupilot.md
§11): each event acts at once with its own parameter (FS_THR_ENABLE, FS_GCS_ENABLE, BATT_FS_*_ACT,
FENCE_ACTION) through ``do_failsafe_action``, but a vehicle on the ground disarms instead
(``should_disarm_on_failsafe``), a landing carries on (FS_OPTIONS bit 3) and AUTO or GUIDED may carry
on (FS_OPTIONS bits 0, 1, 2, 4). A failsafe LAND pauses 4 s before descending.
"""

from __future__ import annotations

from enum import IntEnum
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.battery import BattFailsafe
from autopilot.fence import GIVE_UP_DISTANCE_M
from autopilot.firmware.failsafe import Failsafes

if TYPE_CHECKING:
    from autopilot.firmware.copter import CopterFirmware

RADIO_TIMEOUT_S = 0.5  # FS_RADIO_TIMEOUT_MS: no RC frame for this long (no overrides active)
RADIO_OVERRIDE_TIMEOUT_S = 2.0  # FS_RADIO_RC_OVERRIDE_TIMEOUT_MS: ... while overrides are active
FS_COUNTER = 3  # set_throttle_and_failsafe: three low throttle frames in a row
LAND_PAUSE_S = 4.0  # set_mode_land_with_pause: LAND_WITH_DELAY_MS
ALT_HOLD_MODE = 2  # ArduCopter's ALT_HOLD number (FS_EKF_ACTION 2)
FS_EKF_ACTION_ALTHOLD = 2
FS_EKF_ACTION_LAND_EVEN_STABILIZE = 3


class FailsafeAction(IntEnum):
    """ArduCopter's FailsafeAction (BATT_FS_*_ACT values; FS_THR_ENABLE / FS_GCS_ENABLE map onto it)."""

    NONE = 0
    LAND = 1
    RTL = 2
    SMARTRTL = 3
    SMARTRTL_LAND = 4
    TERMINATE = 5
    AUTO_DO_LAND_START = 6
    BRAKE_LAND = 7


# FS_THR_ENABLE / FS_GCS_ENABLE -> action: 1 RTL, 2 RTL (continue in AUTO), 3 LAND (FS_THR) / SmartRTL
# or RTL (FS_GCS) ... (Copter::failsafe_radio_on_event, failsafe_gcs_on_event).
_RADIO_ACTIONS = {1: FailsafeAction.RTL, 2: FailsafeAction.RTL, 3: FailsafeAction.LAND,
                  4: FailsafeAction.SMARTRTL, 5: FailsafeAction.SMARTRTL_LAND,
                  6: FailsafeAction.AUTO_DO_LAND_START, 7: FailsafeAction.BRAKE_LAND}
_GCS_ACTIONS = {1: FailsafeAction.RTL, 2: FailsafeAction.RTL, 3: FailsafeAction.SMARTRTL,
                4: FailsafeAction.SMARTRTL_LAND, 5: FailsafeAction.LAND,
                6: FailsafeAction.AUTO_DO_LAND_START, 7: FailsafeAction.BRAKE_LAND}
# FS_OPTIONS bits (Copter::FailsafeOption).
RC_CONTINUE_IF_AUTO, GCS_CONTINUE_IF_AUTO, RC_CONTINUE_IF_GUIDED = 1, 2, 4
CONTINUE_IF_LANDING, GCS_CONTINUE_IF_PILOT_CONTROL = 8, 16
# FENCE_ACTION (AC_Fence::Action for Copter).
FENCE_REPORT_ONLY, FENCE_ALWAYS_LAND, FENCE_BRAKE, FENCE_SMARTRTL_OR_LAND = 0, 2, 4, 5  # 1, 3: RTL or LAND


class CopterFailsafes(Failsafes):
    fw: CopterFirmware
    gcs_check_s = 1.0 / 3.0  # three_hz_loop: failsafe_gcs_check
    fence_check_s = 1.0 / 25.0  # SCHED_TASK(fence_check, 25, ...)

    def __init__(self, fw: CopterFirmware) -> None:
        super().__init__(fw)
        self._low_count = 0

    def _option(self, bit: int) -> bool:
        return bool(int(self.fw.params.get("FS_OPTIONS")) & bit)

    def announce(self, kind: str, action: str | None = None) -> None:
        text = f"{kind} Failsafe" if action is None else f"{kind} Failsafe - {action}"
        self.fw.say(text, mavlink.MAV_SEVERITY_WARNING)

    # ---------------------------------------------------------------- radio
    def radio_check(self, now_s: float, new_frame: bool) -> None:
        """Copter::read_radio and set_throttle_and_failsafe."""
        fw = self.fw
        enabled = fw.params.get("FS_THR_ENABLE") != 0
        if new_frame:
            if not enabled:
                return
            throttle = fw.rc.pwm[fw.rc.channel("RCMAP_THROTTLE") - 1]
            if throttle < fw.params.get("FS_THR_VALUE"):
                if self.radio:
                    return
                self._low_count = min(self._low_count + 1, FS_COUNTER)
                if self._low_count >= FS_COUNTER:
                    self._set_radio(True)
            else:
                self._low_count = max(self._low_count - 1, 0)
                if self._low_count == 0 and self.radio:
                    self._set_radio(False)
            return
        if self.radio or not enabled:
            return
        timeout = RADIO_OVERRIDE_TIMEOUT_S if fw.rc.has_active_overrides(now_s) else RADIO_TIMEOUT_S
        if now_s - fw.rc.last_frame_s >= timeout:
            self._set_radio(True)

    def _set_radio(self, on: bool) -> None:
        self.radio = on
        if not on:
            self.fw.say("Radio Failsafe Cleared")
            return
        fw = self.fw
        if not fw.armed:
            return
        action = _RADIO_ACTIONS.get(int(fw.params.get("FS_THR_ENABLE")), FailsafeAction.LAND)
        mode = fw.mode
        if self.should_disarm():
            self.announce("Radio", "Disarming")
            fw.do_disarm("Disarming motors")
            return
        if fw.flight_mode.is_landing and self._option(CONTINUE_IF_LANDING):
            self.announce("Radio", "Continuing Landing")
            action = FailsafeAction.LAND
        elif mode == fw.auto_mode and self._option(RC_CONTINUE_IF_AUTO):
            self.announce("Radio", "Continuing Auto")
            return
        elif (fw.flight_mode.in_guided_mode and self._option(RC_CONTINUE_IF_GUIDED)
              and fw.params.get("FS_GCS_ENABLE") != 0):
            self.announce("Radio", "Continuing Guided Mode")
            return
        else:
            self.announce("Radio")
        self.act(action)

    # ---------------------------------------------------------------- GCS
    def gcs_check(self, now_s: float) -> None:
        """Copter::failsafe_gcs_check (3 Hz)."""
        fw = self.fw
        if fw.params.get("FS_GCS_ENABLE") == 0 or self.gcs_last_seen_s is None:
            return
        late = now_s - self.gcs_last_seen_s > fw.params.get("FS_GCS_TIMEOUT")
        if not late and self.gcs:
            self.gcs = False
            fw.say("GCS Failsafe Cleared")
        elif late and not self.gcs:
            self.gcs = True
            self._gcs_on()

    def _gcs_on(self) -> None:
        """Copter::failsafe_gcs_on_event."""
        fw = self.fw
        fw.rc.clear_overrides()
        action = _GCS_ACTIONS.get(int(fw.params.get("FS_GCS_ENABLE")), FailsafeAction.RTL)
        if not fw.armed:
            self.announce("GCS")
            return
        if self.should_disarm():
            fw.do_disarm("Disarming motors")
            self.announce("GCS", "Disarming")
            return
        if fw.flight_mode.is_landing and self._option(CONTINUE_IF_LANDING):
            self.announce("GCS", "Continuing Landing")
            action = FailsafeAction.LAND
        elif fw.mode == fw.auto_mode and self._option(GCS_CONTINUE_IF_AUTO):
            self.announce("GCS", "Continuing Auto Mode")
            return
        elif self._option(GCS_CONTINUE_IF_PILOT_CONTROL) and not fw.flight_mode.is_autopilot:
            self.announce("GCS", "Continuing Pilot Control")
            return
        else:
            self.announce("GCS")
        self.act(action)

    # ---------------------------------------------------------------- battery, fence
    def battery_event(self, level: BattFailsafe, action: int) -> None:
        """Copter::handle_battery_failsafe."""
        fw = self.fw
        known = action in FailsafeAction._value2member_map_
        desired = FailsafeAction(action) if known else FailsafeAction.NONE
        if self.should_disarm():
            fw.do_disarm("Disarming motors")
            self.announce("Battery", "Disarming")
            return
        if fw.flight_mode.is_landing and self._option(CONTINUE_IF_LANDING) and desired != FailsafeAction.NONE:
            desired = FailsafeAction.LAND
            self.announce("Battery", "Continuing Landing")
        else:
            self.announce("Battery")
        self.act(desired)

    def fence_breached(self, new: int, distance_m: float) -> None:
        """Copter::fence_check: a new breach while armed."""
        fw = self.fw
        action = int(fw.params.get("FENCE_ACTION"))
        if fw.flying:
            fw.say("Fence Breached", mavlink.MAV_SEVERITY_NOTICE)
        if action == FENCE_REPORT_ONLY:
            return
        if not fw.flying:
            fw.do_disarm("Disarming motors")  # landed: disarm, at least it does not fly away
            return
        if distance_m > GIVE_UP_DISTANCE_M or action in (FENCE_ALWAYS_LAND, FENCE_SMARTRTL_OR_LAND):
            self._land(pause=False)
        elif action == FENCE_BRAKE:
            if fw.set_mode(fw.brake_mode) != mavlink.MAV_RESULT_ACCEPTED:
                self._land(pause=False)
        elif fw.set_mode(fw.rtl_mode) != mavlink.MAV_RESULT_ACCEPTED:  # RTL_AND_LAND, SMARTRTL...
            self._land(pause=False)

    # ---------------------------------------------------------------- actions
    def should_disarm(self) -> bool:
        """Copter::should_disarm_on_failsafe: landed (STABILIZE: or throttle zero; AUTO: not started)."""
        fw = self.fw
        landed = not fw.flying
        if fw.mode == fw.stabilize_mode:
            return landed or fw.pilot.throttle_zero
        if fw.mode == fw.auto_mode:
            return landed and not fw.auto_armed
        return landed

    def act(self, action: FailsafeAction) -> None:
        """Copter::do_failsafe_action (no SmartRTL and no DO_LAND_START here: RTL stands in)."""
        fw = self.fw
        if action == FailsafeAction.NONE:
            return
        if action == FailsafeAction.TERMINATE:
            fw.do_disarm("Disarming motors")
            return
        if action == FailsafeAction.LAND:
            self._land(pause=True)
            return
        if action == FailsafeAction.BRAKE_LAND:
            if fw.set_mode(fw.brake_mode) != mavlink.MAV_RESULT_ACCEPTED:
                self._land(pause=True)
            return
        if fw.set_mode(fw.rtl_mode) != mavlink.MAV_RESULT_ACCEPTED:
            self._land(pause=True)  # set_mode_RTL_or_land_with_pause

    def ekf_event(self, on: bool) -> None:
        """Copter::failsafe_ekf_event / failsafe_ekf_off_event: LAND (with its pause) or ALT_HOLD, only
        from a mode that needs a position unless FS_EKF_ACTION is 3."""
        fw = self.fw
        if not on:
            fw.say("EKF Failsafe Cleared")
            return
        action = int(fw.params.get("FS_EKF_ACTION"))
        if not fw.flight_mode.requires_position and action != FS_EKF_ACTION_LAND_EVEN_STABILIZE:
            return
        if action == FS_EKF_ACTION_ALTHOLD:
            if fw.set_mode(ALT_HOLD_MODE) != mavlink.MAV_RESULT_ACCEPTED:
                self._land(pause=True)
            return
        self._land(pause=True)

    def _land(self, *, pause: bool) -> None:
        fw = self.fw
        fw.set_mode(fw.land_mode)
        if pause and fw.mode == fw.land_mode:
            fw.flight_mode.pause_until_s = fw.time_s + LAND_PAUSE_S  # type: ignore[attr-defined]
