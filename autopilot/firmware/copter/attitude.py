"""SET_ATTITUDE_TARGET for the copter in GUIDED (ArduCopter GCS_MAVLink_Copter.cpp
``handle_message_set_attitude_target`` and ModeGuided's angle control; docs/reference/ardupilot.md §8.6).

The message is taken only in GUIDED and in the air. Refused, the vehicle stops and holds (ArduCopter
calls ``mode_guided.init``): the thrust field ignored, a quaternion that is not of unit length
(+-1e-3), body rates given for some axes only. The thrust is a climb rate: 0.5 holds the altitude,
1 climbs at WPNAV_SPEED_UP, 0 descends at WPNAV_SPEED_DN. With the attitude ignored the body rates drive the
attitude (integrated here: the inner loop takes angles). Without a new target for GUID_TIMEOUT the
vehicle levels and holds its altitude and heading, as ArduCopter's angle control does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.control.quad import QuadSetpoint
from autopilot.firmware.base import NavOutput
from autopilot.nav import NavState
from autopilot.pid import wrap_pi

if TYPE_CHECKING:
    from autopilot.firmware.copter import CopterFirmware

_ROLL_RATE_IGNORE = mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
_PITCH_RATE_IGNORE = mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
_YAW_RATE_IGNORE = mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE
_THROTTLE_IGNORE = mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE
_ATTITUDE_IGNORE = mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
UNIT_QUATERNION_TOL = 1e-3  # Quaternion::is_unit_length


@dataclass(slots=True)
class AttitudeSetpoint:
    """Roll, pitch, yaw [rad] (or body rates) and a climb rate [m/s, up > 0] from SET_ATTITUDE_TARGET."""

    received_s: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    rates: tuple[float, float, float] | None  # body p, q, r when the attitude is ignored
    climb_mps: float


def quaternion_euler(q: tuple[float, float, float, float]) -> tuple[float, float, float]:
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def decode(
    fw: CopterFirmware,
    type_mask: int,
    q: tuple[float, float, float, float],
    rates: tuple[float, float, float],
    thrust: float,
) -> AttitudeSetpoint | None:
    """The setpoint, or None when ArduCopter would refuse it (and stop the vehicle)."""
    if type_mask & _THROTTLE_IGNORE or not math.isfinite(thrust):
        return None
    n = fw.nav
    assert n is not None
    ignore = [bool(type_mask & b) for b in (_ROLL_RATE_IGNORE, _PITCH_RATE_IGNORE, _YAW_RATE_IGNORE)]
    if any(ignore) and not all(ignore):
        return None  # body rates: all or none
    use_rates = not any(ignore)
    if type_mask & _ATTITUDE_IGNORE:
        if not use_rates:
            return None
        roll, pitch, yaw = n.roll_rad, n.pitch_rad, n.yaw_rad
    else:
        if abs(math.sqrt(sum(v * v for v in q)) - 1.0) > UNIT_QUATERNION_TOL:
            return None
        roll, pitch, yaw = quaternion_euler(q)
        use_rates = False  # with an attitude, the rates only feed forward in ArduCopter: not modelled
    t = max(0.0, min(1.0, thrust))
    params = fw.params
    if t > 0.5:
        climb = (t - 0.5) * 2.0 * fw.speed_up_mps
    else:
        climb = (t - 0.5) * 2.0 * fw.speed_dn_mps
    tilt = params.get("ANGLE_MAX")
    roll, pitch = max(-tilt, min(tilt, roll)), max(-tilt, min(tilt, pitch))
    return AttitudeSetpoint(fw.time_s, roll, pitch, yaw, rates if use_rates else None, climb)


def run(fw: CopterFirmware, sp: AttitudeSetpoint, nav: NavState, dt_s: float) -> tuple[float, ...]:
    """One control step flying the attitude setpoint (levelled after GUID_TIMEOUT)."""
    if fw.time_s - sp.received_s > fw.params.get("GUID_TIMEOUT"):
        sp.roll_rad = sp.pitch_rad = sp.climb_mps = 0.0
        sp.rates = None
    elif sp.rates is not None:
        tilt = fw.params.get("ANGLE_MAX")
        p, q, r = sp.rates
        sp.roll_rad = max(-tilt, min(tilt, sp.roll_rad + p * dt_s))
        sp.pitch_rad = max(-tilt, min(tilt, sp.pitch_rad + q * dt_s))
        sp.yaw_rad = wrap_pi(sp.yaw_rad + r * dt_s)
    ref = fw.reference
    ref.hold_keep_yaw(nav)  # a later position or velocity target starts from here
    ref.yaw_rad = sp.yaw_rad
    fw.nav_output = NavOutput(sp.yaw_rad, sp.yaw_rad)
    setpoint = QuadSetpoint(
        horizontal="attitude",
        roll_rad=sp.roll_rad,
        pitch_rad=sp.pitch_rad,
        vertical="climb_rate",
        vd_mps=-sp.climb_mps,
        yaw_mode="angle",
        yaw_rad=sp.yaw_rad,
    )
    return tuple(fw.controller.update(nav, setpoint, dt_s))
