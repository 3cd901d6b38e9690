"""The pilot's sticks as ArduCopter's pilot modes read them (ArduCopter/mode.cpp, Attitude.cpp;
docs/reference/ardupilot.md §10):

- lean angles: roll and pitch sticks through ``rc_input_to_roll_pitch`` (each stick a tangent of
  ANGLE_MAX, the pair limited to ANGLE_MAX together); nothing until an RC input has come, nothing in
  an RC failsafe (``get_pilot_desired_lean_angles``);
- yaw rate: the yaw stick (``norm_input_dz``) times PILOT_Y_RATE;
- STABILIZE throttle: ``get_pilot_desired_throttle``, the stick's middle giving MOT_THST_HOVER;
- ALT_HOLD / LOITER climb rate: ``get_pilot_desired_climb_rate``, PILOT_SPEED_UP above the dead
  band THR_DZ around the middle, PILOT_SPEED_DN (0: PILOT_SPEED_UP) below, 0 without RC or in an RC
  failsafe, slewed at PILOT_ACCEL_Z;
- LOITER: the roll/pitch sticks ask a horizontal velocity up to LOIT_SPEED.

The throttle here is a fraction of the rotors' full thrust (a linear thrust curve: ArduPilot's
MOT_THST_EXPO = 0).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from autopilot.firmware.copter import CopterFirmware

ANGLE_MAX_CAP_RAD = math.radians(85.0)  # rc_input_to_roll_pitch limits angle_max to 85 deg
LANDED_ALT_M = 0.5  # the land detector of the pilot modes: this low,
LANDED_SPEED_MPS = 0.1  # this still,
LANDED_FOR_S = 1.0  # for this long (LAND_DETECTOR_TRIGGER_SEC), with no climb asked


class PilotInput:
    """Stick positions in the units the pilot modes fly with."""

    def __init__(self, fw: CopterFirmware) -> None:
        self.fw = fw
        self.climb_mps = 0.0  # the slewed climb-rate demand (ALT_HOLD, LOITER)

    @property
    def active(self) -> bool:
        """RC has been seen and is not in failsafe (has_ever_seen_rc_input && !failsafe.radio)."""
        return self.fw.rc.seen and not self.fw.failsafes.radio

    def lean_angles(self) -> tuple[float, float]:
        """(roll, pitch) [rad] the sticks ask for."""
        if not self.active:
            return 0.0, 0.0
        rc = self.fw.rc
        roll_in = rc.angle(rc.channel("RCMAP_ROLL"))
        pitch_in = rc.angle(rc.channel("RCMAP_PITCH"))
        if roll_in == 0.0 and pitch_in == 0.0:
            return 0.0, 0.0
        angle_max = min(self.fw.params.get("ANGLE_MAX"), ANGLE_MAX_CAP_RAD)
        tx = -math.tan(angle_max * pitch_in)
        ty = math.tan(angle_max * roll_in)
        limit = math.tan(angle_max)
        length = math.hypot(tx, ty)
        if length > limit:
            tx, ty = tx * limit / length, ty * limit / length
        pitch = -math.atan(tx)
        roll = math.atan(math.cos(pitch) * ty)
        return roll, pitch

    def yaw_rate(self) -> float:
        """[rad/s], clockwise (seen from above) positive."""
        if not self.active:
            return 0.0
        rc = self.fw.rc
        return rc.angle(rc.channel("RCMAP_YAW")) * self.fw.params.get("PILOT_Y_RATE")

    def _throttle_in(self) -> tuple[float, float]:
        rc = self.fw.rc
        ch = rc.channel("RCMAP_THROTTLE")
        return min(max(rc.range(ch), 0.0), 1.0), rc.range_mid(ch)

    @property
    def throttle_zero(self) -> bool:
        """ap.throttle_zero: the throttle stick at its bottom (no RC: zero)."""
        return self._throttle_in()[0] <= 0.0

    def throttle(self) -> float:
        """STABILIZE's throttle, 0..1 of full thrust (get_pilot_desired_throttle)."""
        control, mid = self._throttle_in()
        if mid <= 0.0:
            mid = 0.5
        if control < mid:
            t_in = control * 0.5 / mid
        else:
            t_in = 0.5 + (control - mid) * 0.5 / (1.0 - mid)
        hover = self.fw.params.get("MOT_THST_HOVER")
        expo = min(max(-(hover - 0.5) / 0.375, -0.5), 1.0)
        return t_in * (1.0 - expo) + expo * t_in * t_in * t_in

    def climb_rate(self, dt_s: float) -> float:
        """[m/s, up > 0] the throttle asks for, slewed at PILOT_ACCEL_Z."""
        want = 0.0
        if self.active:
            control, mid = self._throttle_in()
            g = self.fw.params.get
            dz = g("THR_DZ") / 1000.0
            top, bottom = mid + dz, mid - dz
            if control < bottom and bottom > 0:
                down = g("PILOT_SPEED_DN") or g("PILOT_SPEED_UP")
                want = down * (control - bottom) / bottom
            elif control > top and top < 1.0:
                want = g("PILOT_SPEED_UP") * (control - top) / (1.0 - top)
        step = self.fw.params.get("PILOT_ACCEL_Z") * dt_s
        self.climb_mps += max(-step, min(step, want - self.climb_mps))
        return self.climb_mps

    def loiter_velocity(self) -> tuple[float, float]:
        """(forward, right) [m/s] LOITER's sticks ask for, within LOIT_SPEED."""
        if not self.active:
            return 0.0, 0.0
        rc = self.fw.rc
        speed = self.fw.params.get("LOIT_SPEED")
        return -rc.angle(rc.channel("RCMAP_PITCH")) * speed, rc.angle(rc.channel("RCMAP_ROLL")) * speed
