"""One vehicle's firmware and physics in this process, no MAVLink and no clock: the same code a SITL
process runs, stepped frame by frame, for benches and tests that study a loop (speed steps, path
following, velocity-command sequences) faster than a real SITL would.

    rig = Rig("quad")
    rig.bring_up(altitude_m=8.0)          # EKF ready, GUIDED, armed, taken off
    rig.velocity(0.5, 0.0, yaw_rad=0.0)   # as SET_POSITION_TARGET_LOCAL_NED velocity + yaw puts it
    rig.frame()                           # one guidance period of physics + firmware
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.firmware import make_firmware
from autopilot.geodetic import DEFAULT_HOME, Home
from autopilot.nav import NavState
from sitl.vehicles import make_vehicle

_M = mavlink
_IGNORE_ACC = _M.POSITION_TARGET_TYPEMASK_AX_IGNORE | _M.POSITION_TARGET_TYPEMASK_AY_IGNORE \
    | _M.POSITION_TARGET_TYPEMASK_AZ_IGNORE
# What the ground station's link sends (groundstation/vehicles/link.py): velocity + yaw, or position + yaw.
MASK_VELOCITY_YAW = _M.POSITION_TARGET_TYPEMASK_X_IGNORE | _M.POSITION_TARGET_TYPEMASK_Y_IGNORE \
    | _M.POSITION_TARGET_TYPEMASK_Z_IGNORE | _IGNORE_ACC | _M.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
MASK_POSITION_YAW = _M.POSITION_TARGET_TYPEMASK_VX_IGNORE | _M.POSITION_TARGET_TYPEMASK_VY_IGNORE \
    | _M.POSITION_TARGET_TYPEMASK_VZ_IGNORE | _IGNORE_ACC | _M.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
EKF_WAIT_S = 60.0  # bounded waits, as a client's
TAKEOFF_WAIT_S = 120.0


class Rig:
    """Physics at ``physics_dt_s`` and the firmware, advanced ``frame_s`` at a time."""

    def __init__(self, vehicle_class: str, params: str | None = None, *, home: Home = DEFAULT_HOME,
                 physics_dt_s: float = 0.01, frame_s: float = 0.1, **vehicle_kwargs: object) -> None:
        self.sim = make_vehicle(vehicle_class, params, physics_dt_s=physics_dt_s, **vehicle_kwargs)
        self.fw = make_firmware(vehicle_class, params, home)
        self.physics_dt_s = physics_dt_s
        self.frame_s = frame_s
        self._steps = int(round(frame_s / physics_dt_s))
        self.nav: NavState = self.sim.nav()
        self.fw.observe(self.nav)

    def frame(self) -> None:
        """One frame: ``frame_s`` of physics steps, the firmware running at each."""
        for _ in range(self._steps):
            self.sim.step(self.fw.update(self.nav, self.physics_dt_s))
            self.nav = self.sim.nav()
        self.fw.observe(self.nav)

    def bring_up(self, altitude_m: float | None = None, tolerance_m: float = 0.3) -> None:
        """As the ground station does it: wait for the EKF, GUIDED, arm, and take off to ``altitude_m``
        (flying classes; None for a vehicle on the water)."""
        fw = self.fw
        for _ in range(int(EKF_WAIT_S / self.frame_s)):
            self.frame()
            if fw.ekf_ready:
                break
        fw.set_mode(fw.guided_mode)
        if fw.arm() != mavlink.MAV_RESULT_ACCEPTED:
            raise RuntimeError(f"arm refused: {fw.prearm_failures()}")
        if altitude_m is None:
            return
        fw.command(mavlink.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, math.nan, math.nan, math.nan, altitude_m))
        for _ in range(int(TAKEOFF_WAIT_S / self.frame_s)):
            if abs(-self.nav.down_m - altitude_m) <= tolerance_m:
                break
            self.frame()

    def velocity(self, vn_mps: float, ve_mps: float, vd_mps: float = 0.0, yaw_rad: float = 0.0) -> None:
        self.fw.setpoint_local(mavlink.MAV_FRAME_LOCAL_NED, MASK_VELOCITY_YAW, (0.0, 0.0, 0.0),
                               (vn_mps, ve_mps, vd_mps), yaw_rad, 0.0)

    def position(self, north_m: float, east_m: float, down_m: float, yaw_rad: float = 0.0) -> None:
        self.fw.setpoint_local(mavlink.MAV_FRAME_LOCAL_NED, MASK_POSITION_YAW, (north_m, east_m, down_m),
                               (0.0, 0.0, 0.0), yaw_rad, 0.0)
