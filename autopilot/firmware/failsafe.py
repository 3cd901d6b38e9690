"""What notices trouble, and when: the RC loop (mode switch, radio loss), the GCS heartbeat
timeout, the battery monitor and the geofence, each at its ArduPilot scheduler rate on sim time.

``Failsafes`` is the detection a family shares; what the vehicle then does is the family's
(``autopilot/firmware/rover/failsafe.py`` as Rover/failsafe.cpp, ``copter/failsafe.py`` as
ArduCopter/events.cpp; docs/reference/ardupilot.md §11). The firmware calls ``run`` only when
``next_s`` has come, so a vehicle with nothing to watch (no RC input yet, failsafes off, fence off)
pays one comparison per physics step.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.battery import BattFailsafe

if TYPE_CHECKING:
    from autopilot.firmware.base import Firmware

# ekf_check (Copter and Rover ekf_check.cpp): at 10 Hz, EKF_CHECK_ITERATIONS_MAX = 10 bad checks in a row
# (1 s) trigger the EKF failsafe; good checks count back down and clear it at zero.
EKF_CHECK_S = 0.1
EKF_CHECK_ITERATIONS_MAX = 10
RC_LOOP_S = 0.01  # the RC loop (Copter rc_loop, Rover read_radio) runs every physics step
IDLE_RECHECK_S = 0.1  # with nothing to watch, look again this often (a parameter may switch one on)


class Failsafes:
    """Detection shared by the families; the hooks at the bottom are the family's actions."""

    gcs_check_s = 0.1  # Rover gcs_failsafe_check at 10 Hz (Copter: 3 Hz)
    fence_check_s = 0.1  # Rover fence_check at 10 Hz (Copter: 25 Hz)

    def __init__(self, fw: Firmware) -> None:
        self.fw = fw
        self.next_s = 0.0
        self.radio = False  # failsafe.radio
        self.gcs = False  # failsafe.gcs
        self.gcs_last_seen_s: float | None = None  # sysid_mygcs_last_seen_time_ms (None = never)
        self._next_gcs_s = 0.0
        self._next_fence_s = 0.0
        self._rc_frames_seen = 0
        self.ekf = False  # failsafe.ekf
        self.ekf_fail_count = 0
        self._next_ekf_s = 0.0

    # ---------------------------------------------------------------- inputs
    def gcs_seen(self, now_s: float) -> None:
        """A HEARTBEAT, RC_CHANNELS_OVERRIDE or MANUAL_CONTROL from SYSID_MYGCS."""
        self.gcs_last_seen_s = now_s

    @property
    def any_triggered(self) -> bool:
        """Copter's any_failsafe_triggered / Rover's failsafe.triggered: HEARTBEAT goes CRITICAL."""
        return self.radio or self.gcs or self.ekf or self.fw.battery.failsafe != BattFailsafe.NONE

    # ---------------------------------------------------------------- the loop
    def run(self, now_s: float) -> None:
        fw = self.fw
        nxt = now_s + IDLE_RECHECK_S
        rc = fw.rc
        if rc.seen:
            self.rc_loop(now_s, rc.frames != self._rc_frames_seen)
            self._rc_frames_seen = rc.frames
            nxt = now_s + RC_LOOP_S
        if fw.params.get("FS_GCS_ENABLE") != 0 or self.gcs:
            if now_s + 1e-9 >= self._next_gcs_s:
                self._next_gcs_s = now_s + self.gcs_check_s
                self.gcs_check(now_s)
            nxt = min(nxt, self._next_gcs_s)
        battery = fw.battery
        if fw.armed and battery.due(now_s):
            found = battery.check(now_s)
            if found is not None:
                level, text = found
                fw.say(text, mavlink.MAV_SEVERITY_WARNING)
                action = fw.params.get("BATT_FS_LOW_ACT" if level == BattFailsafe.LOW else "BATT_FS_CRT_ACT")
                self.battery_event(level, int(action))
        if fw.fence.enabled or fw.fence.breaches:
            if now_s + 1e-9 >= self._next_fence_s:
                self._next_fence_s = now_s + self.fence_check_s
                self.fence_check(now_s)
            nxt = min(nxt, self._next_fence_s)
        if fw.uses_ekf or self.ekf:
            if now_s + 1e-9 >= self._next_ekf_s:
                self._next_ekf_s = now_s + EKF_CHECK_S
                self.ekf_check()
            nxt = min(nxt, self._next_ekf_s)
        self.next_s = nxt

    def ekf_check(self) -> None:
        """Copter/Rover ekf_check: the variances over FS_EKF_THRESH, or no position, for 1 s."""
        fw = self.fw
        thresh = fw.params.get("FS_EKF_THRESH")
        ekf = fw.ekf
        if not fw.armed or thresh <= 0.0 or not fw.uses_ekf or ekf is None or not self.ekf_enabled():
            self.ekf_fail_count = 0
            if self.ekf:
                self.ekf = False
                self.ekf_event(False)
            return
        if not ekf.position_ok or ekf_over_threshold(ekf.variances(), thresh):
            if not self.ekf:
                self.ekf_fail_count += 1
                if self.ekf_fail_count >= EKF_CHECK_ITERATIONS_MAX:
                    self.ekf_fail_count = EKF_CHECK_ITERATIONS_MAX
                    self.ekf = True
                    fw.say("EKF variance", mavlink.MAV_SEVERITY_CRITICAL)
                    self.ekf_event(True)
        elif self.ekf_fail_count > 0:
            self.ekf_fail_count -= 1
            if self.ekf and self.ekf_fail_count == 0:
                self.ekf = False
                self.ekf_event(False)

    def rc_loop(self, now_s: float, new_frame: bool) -> None:
        """One RC loop: radio failsafe detection (family), then the mode switch."""
        self.radio_check(now_s, new_frame)
        if not self.radio:
            self.fw.rc.read_mode_switch(now_s)

    def fence_check(self, now_s: float) -> None:
        fw = self.fw
        nav = fw.nav
        if nav is None:
            return
        fence = fw.fence
        before = fence.breaches
        shapes = fence.shapes(fw.missions.store, fw.home)
        alt = fw.home_ned[2] - nav.down_m
        new = fence.check(nav.north_m, nav.east_m, alt, fw.home_ned[:2], shapes, now_s)
        if new:
            fw.events.append("fence_status")  # record_breach sends FENCE_STATUS at once
            if fw.armed:
                self.fence_breached(new, fence.breach_distance_m)
        elif before and not fence.breaches:
            fw.events.append("fence_status")

    # ---------------------------------------------------------------- family hooks
    def ekf_enabled(self) -> bool:
        """Whether the family runs its EKF check (Rover: not with FS_EKF_ACTION 0)."""
        return True

    def ekf_event(self, on: bool) -> None:
        """The EKF failsafe began (``on``) or cleared."""

    def radio_check(self, now_s: float, new_frame: bool) -> None:
        """Decide whether RC input has been lost (and act)."""

    def gcs_check(self, now_s: float) -> None:
        """Decide whether the ground station has been lost (and act)."""

    def battery_event(self, level: BattFailsafe, action: int) -> None:
        """The battery reached a new failsafe level; ``action`` is BATT_FS_LOW_ACT / _CRT_ACT."""

    def fence_breached(self, new: int, distance_m: float) -> None:
        """A new breach of the fence types ``new`` while armed, ``distance_m`` outside."""


def ekf_over_threshold(variances: tuple[float, float, float, float], thresh: float) -> bool:
    """ekf_over_threshold (Copter and Rover): two of compass, velocity and position over FS_EKF_THRESH,
    or the velocity over twice it (counted as two)."""
    vel, pos, _hgt, mag = variances
    count = 1 if mag >= thresh else 0
    if vel >= 2.0 * thresh:
        count += 2
    elif vel >= thresh:
        count += 1
    return (pos >= thresh and count >= 1) or count >= 2
