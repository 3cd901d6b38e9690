"""Rover MANUAL: the pilot's sticks drive the thrusters (Rover/mode_manual.cpp and
AP_MotorsUGV::output_skid_steering; docs/reference/ardupilot.md §10).

Steering (RCMAP_ROLL) and throttle (RCMAP_THROTTLE) are read as angles about their trims
(-1..1, ArduPilot's +-4500 and +-100); a twin-thruster boat is skid-steered: port = throttle +
steering, starboard = throttle - steering, and when the two add up to more than full, MOT_STR_THR_MIX
(0.5 here as in ArduPilot) shares the room between them. Without RC input the sticks are centred and
the thrusters rest.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from autopilot.firmware.base import NavOutput
from autopilot.firmware.mode import Mode
from autopilot.nav import NavState

if TYPE_CHECKING:
    from autopilot.firmware.rover import RoverFirmware


def skid_steer(steering: float, throttle: float, mix: float) -> tuple[float, float]:
    """(port, starboard) in -1..1 from steering and throttle in -1..1 (output_skid_steering)."""
    steering = max(-1.0, min(1.0, steering))
    throttle = max(-1.0, min(1.0, throttle))
    saturation = abs(steering) + abs(throttle)
    if saturation > 1.0:
        mix = max(0.0, min(1.0, mix))
        fair = 1.0 / saturation
        if mix >= 0.5:  # steering first: it keeps up to all of its share, throttle takes the rest
            steering *= fair + (1.0 - fair) * (mix - 0.5) / 0.5
            rest = 1.0 - abs(steering)
            throttle = -rest if throttle < 0 else rest
        else:  # throttle first
            throttle *= fair + (1.0 - fair) * (0.5 - mix) / 0.5
            rest = 1.0 - abs(throttle)
            steering = -rest if steering < 0 else rest
    return throttle + steering, throttle - steering


class ModeManual(Mode):
    fw: RoverFirmware
    requires_position = False
    has_manual_input = True

    def update(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        fw = self.fw
        rc = fw.rc
        if not rc.seen:
            return fw.stop(nav)
        steering = rc.angle(rc.channel("RCMAP_ROLL"))
        throttle = rc.angle(rc.channel("RCMAP_THROTTLE"))
        port, stbd = skid_steer(steering, throttle, fw.params.get("MOT_STR_THR_MIX"))
        fw.nav_output = NavOutput(nav.yaw_rad, nav.yaw_rad)
        fw.controller.reset()  # the loops are not flying: a later mode starts them afresh
        return (100.0 * port, 100.0 * stbd)
