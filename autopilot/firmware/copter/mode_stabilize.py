"""Copter STABILIZE: the pilot flies the attitude and the throttle (ArduCopter/mode_stabilize.cpp).

The roll and pitch sticks give lean angles, the yaw stick a yaw rate, the throttle stick the thrust
(``pilot.py``; the middle of the stick is the hover throttle). On the ground the rotors idle until
the throttle rises above half the hover throttle (ArduCopter's non-takeoff throttle); a vehicle that
sits low and still for a second with too little thrust to climb has landed. Without RC input the
throttle reads zero, as a disconnected receiver does: the boot mode, not one to fly without sticks.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from autopilot.firmware.mode import Mode
from autopilot.nav import NavState
from autopilot.pid import wrap_pi

if TYPE_CHECKING:
    from autopilot.firmware.copter import CopterFirmware


class ModeStabilize(Mode):
    fw: CopterFirmware
    requires_position = False
    runs_on_ground = True  # the throttle stick takes off

    def update(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        fw = self.fw
        pilot = fw.pilot
        throttle = pilot.throttle()
        thrust_n = throttle * fw.thrust_max_n
        weight_n = fw.controller.airframe.weight_n  # type: ignore[attr-defined]
        if not fw.flying:
            if throttle <= 0.5 * fw.params.get("MOT_THST_HOVER"):
                return fw.idle_outputs()  # the firmware idles the rotors on the ground
            fw.flying = True
            fw.landed_for_s = 0.0
        elif thrust_n < weight_n and fw.landed_check(nav, dt_s):
            fw.flying = False
            return fw.idle_outputs()
        elif thrust_n >= weight_n:
            fw.landed_for_s = 0.0
        roll, pitch = pilot.lean_angles()
        ref = fw.reference
        ref.hold_keep_yaw(nav)  # a later position mode starts from here
        if pilot.active:
            ref.yaw_rad = wrap_pi(ref.yaw_rad + pilot.yaw_rate() * dt_s)
        sp = fw.setpoints.make(roll_rad=roll, pitch_rad=pitch, thrust_n=thrust_n, yaw_rad=ref.yaw_rad)
        return tuple(fw.controller.update(nav, sp, dt_s))
