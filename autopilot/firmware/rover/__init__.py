"""ArduPilot Rover semantics for the boat (the ASV): mode numbers, the firmware, its profile.

HOLD stops the thrusters; LOITER and the end of RTL keep station (drive back when pushed beyond
LOIT_RADIUS); GUIDED takes velocity, heading, turn-rate or position targets, and a velocity or
heading target older than GUID_TIMEOUT falls back to LOITER (docs/reference/ardupilot.md §2.3).
The modes live one per module (``mode_*.py``); what several of them share (station keeping,
stopping) is here, as ArduPilot keeps it in its Rover ``Mode`` base.
"""

from __future__ import annotations

import math
from enum import IntEnum

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot import PARAMS_DIR, paramfile
from autopilot.control import HeadingSpeedController
from autopilot.control.asv import AsvController, AsvGains
from autopilot.firmware.auto import mission_param_specs
from autopilot.firmware.base import Firmware, NavOutput
from autopilot.firmware.mode import Mode
from autopilot.firmware.param_specs import FamilyDefaults
from autopilot.firmware.profiles import FirmwareProfile, SignedPercentScaling, register
from autopilot.firmware.rover.failsafe import RoverFailsafes
from autopilot.firmware.rover.mode_auto import ModeAuto
from autopilot.firmware.rover.mode_guided import ModeGuided
from autopilot.firmware.rover.mode_hold import ModeHold
from autopilot.firmware.rover.mode_loiter import ModeLoiter
from autopilot.firmware.rover.mode_manual import ModeManual
from autopilot.firmware.rover.mode_rtl import ModeRTL
from autopilot.firmware.setpoints import GuidedTarget
from autopilot.geodetic import Home
from autopilot.nav import NavState
from autopilot.parameters import (
    INT8,
    PROJECT_PREFIX,
    ParamSpec,
    gains_from_table,
    gains_param_specs,
    gains_specs,
)
from autopilot.pid import wrap_pi
from autopilot.rc import ManualAxes


class RoverMode(IntEnum):
    """ArduPilot Rover's mode numbers (Rover/mode.h), the ones this boat has."""

    MANUAL = 0
    HOLD = 4
    LOITER = 5
    AUTO = 10
    RTL = 11
    GUIDED = 15


_STOPPED_MPS = 0.05  # station keeping: below this the thrusters rest
NAV_SPEED_K = f"{PROJECT_PREFIX}NAV_SPEED_K"

_ALIASES = {
    "heading": "HDG",
    "speed": "SPD",
    "speed_max_mps": "VMAX",
    "arm_m": "ARM",
    "thrust_max_n": "THR_MAX",
    "drag_lin_kgps": "DRAG_LIN",
    "drag_quad_kgpm": "DRAG_QUAD",
    "command_quantum_pct": "CMD_QUANT",
    "speed_ref_filter_s": "SPD_FILT",
    "ff_mass_kg": "FF_MASS",
    "command_dead_zone_pct": "CMD_DZ",
    "speed_measurement": "SPD_MEAS",
}
GAINS_PREFIX = PROJECT_PREFIX[:-1]  # the heading and speed loops are ours, not ArduPilot's ATC_*


class RoverFirmware(Firmware):
    """Boat firmware: two thrusters in percent, driven through a heading and speed controller."""

    mav_type = mavlink.MAV_TYPE_SURFACE_BOAT
    mode_classes: dict[IntEnum, type[Mode]] = {
        RoverMode.MANUAL: ModeManual,
        RoverMode.HOLD: ModeHold,
        RoverMode.LOITER: ModeLoiter,
        RoverMode.AUTO: ModeAuto,
        RoverMode.RTL: ModeRTL,
        RoverMode.GUIDED: ModeGuided,
    }
    boot_mode = RoverMode.HOLD
    guided_mode = RoverMode.GUIDED
    rtl_mode = RoverMode.RTL
    auto_mode = RoverMode.AUTO
    manual_mode = RoverMode.MANUAL  # MIS_DONE_BEHAVE = 3
    loiter_mode = RoverMode.LOITER  # where a guided timeout falls back to
    fs_ekf_action = (1, 2)  # FS_EKF_ACTION: 1 Hold (default), 2 report only, 0 off
    hold_mode = RoverMode.HOLD  # failsafes' last resort
    banner_text = "coopsim boat SITL (ArduPilot Rover semantics)"
    arm_text = "Throttle armed"
    disarm_text = "Throttle disarmed"
    output_scaling = SignedPercentScaling()
    # Rover/Parameters.cpp and radio.cpp: MODE_CH 8, MODE1..6 MANUAL, dead zone 30 on the mapped
    # channels, FS_THR_VALUE 910, no low-voltage default, a boat frame, circle + polygon fences.
    family = FamilyDefaults("MODE_CH", 8, "MODE", int(RoverMode.MANUAL), {1: 30, 2: 30, 3: 30, 4: 30}, 910,
                            0.0, 5, 2, 6)
    # GCS_MAVLINK_Rover::handle_manual_control_axes: y steers, z is the throttle (-1000..1000).
    manual_axes = ManualAxes(None, ("RCMAP_ROLL", 1000, 2000.0, False),
                             ("RCMAP_THROTTLE", 1000, 2000.0, False), None)
    failsafe_class = RoverFailsafes

    def __init__(self, home: Home, controller: HeadingSpeedController, *, top_speed_mps: float = 1.5) -> None:
        gains = controller.gains
        self._gains_names = gains_specs(GAINS_PREFIX, gains, _ALIASES)
        specs = [
            ParamSpec("WP_SPEED", 0.5, 0.05, top_speed_mps, unit="m/s", description="position targets, RTL"),
            ParamSpec(f"{PROJECT_PREFIX}SPEED_MAX", top_speed_mps, 0.05, 5.0, unit="m/s",
                      description="velocity setpoint clamp"),
            ParamSpec("WP_RADIUS", 1.0, 0.1, 50.0, unit="m", description="arrival radius"),
            ParamSpec("LOIT_RADIUS", 2.0, 0.2, 100.0, unit="m", description="station-keeping radius"),
            ParamSpec(f"{PROJECT_PREFIX}NAV_SPEED_K", 0.3, 0.01, 10.0, unit="1/s",
                      description="approach speed per metre to go"),
            ParamSpec("NAVL1_PERIOD", 20.0, 1.0, 60.0, unit="s", description="AUTO track: L1 period"),
            ParamSpec("NAVL1_DAMPING", 0.75, 0.6, 1.0, description="AUTO track: L1 damping"),
            ParamSpec("MIS_DONE_BEHAVE", 0, 0, 3, ptype=INT8, description="mission end: 0 stop, 1 loiter"),
            ParamSpec("FS_ACTION", 2, 0, 6, ptype=INT8, description="radio / GCS failsafe action (2 Hold)"),
            ParamSpec("FS_TIMEOUT", 1.5, 1.0, 100.0, unit="s", description="a failsafe lasts this long: act"),
            ParamSpec("MOT_STR_THR_MIX", 0.5, 0.2, 1.0, description="steering over throttle priority"),
            *mission_param_specs(),
            *gains_param_specs(GAINS_PREFIX, gains, _ALIASES),
        ]
        super().__init__(home, specs)
        self.controller = controller
        self.params.watch(PROJECT_PREFIX, self._gains_changed)
        self.hold_point: tuple[float, float] | None = None  # where station is kept (None = here)
        self.holding = False  # inside the station-keeping circle, drifting

    def _gains_changed(self, name: str, value: float) -> None:
        if name not in self._gains_names:
            return
        gains = gains_from_table(self.controller.gains, self._gains_names, self.params)
        self.controller = self.controller.with_gains(gains)  # raises ValueError if the gains are refused

    def system_status(self) -> int:
        if self.failsafes.any_triggered:
            return mavlink.MAV_STATE_CRITICAL
        if not self.armed or self.mode == RoverMode.HOLD:
            return mavlink.MAV_STATE_STANDBY
        return mavlink.MAV_STATE_ACTIVE

    def here(self) -> tuple[float, float]:
        n = self.nav
        return (n.north_m, n.east_m) if n is not None else (0.0, 0.0)

    def hold_target(self) -> GuidedTarget | None:
        """The station-keeping point as POSITION_TARGET_LOCAL_NED reports it."""
        if self.hold_point is None:
            return None
        return GuidedTarget(self.time_s, self.hold_point[0], self.hold_point[1])

    def _mode_changed(self) -> None:
        self.holding = False
        self.controller.reset()
        self.hold_point = None

    def _on_arm(self) -> None:
        self.controller.reset()
        self.flight_mode.on_arm()

    def idle_outputs(self) -> tuple[float, ...]:
        return (0.0, 0.0)

    def _current_a(self, out: tuple[float, ...]) -> float:
        return 0.5 + 10.0 * (abs(out[0]) + abs(out[1])) / 200.0

    # ---------------------------------------------------------------- what the modes share
    def stop(self, nav: NavState) -> tuple[float, ...]:
        """Thrusters off (HOLD; MANUAL without RC sticks)."""
        self.nav_output = NavOutput(nav.yaw_rad, nav.yaw_rad)
        self.controller.reset()
        return (0.0, 0.0)

    def keep_station(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        """Keep station at the hold point, or here when there is none yet."""
        if self.hold_point is None:
            self.hold_point = (nav.north_m, nav.east_m)
        return self.station(nav, self.hold_point, dt_s)

    def station(self, nav: NavState, point: tuple[float, float], dt_s: float) -> tuple[float, ...]:
        """Go to ``point`` and keep station there: drift freely inside LOIT_RADIUS, drive back
        (to within WP_RADIUS) when pushed outside it."""
        dn, de = point[0] - nav.north_m, point[1] - nav.east_m
        dist = math.hypot(dn, de)
        if self.holding and dist > self.params.get("LOIT_RADIUS"):
            self.holding = False
        elif not self.holding and dist < self.params.get("WP_RADIUS"):
            self.holding = True
            self.controller.reset()
        bearing = math.atan2(de, dn) if dist > 1e-6 else nav.yaw_rad
        if self.holding:
            self.nav_output = NavOutput(nav.yaw_rad, bearing, dist)
            if nav.ground_speed_mps > _STOPPED_MPS:
                # Brake (the speed loop reverses the thrusters) instead of coasting out of the circle.
                return tuple(self.controller.update(nav, nav.yaw_rad, 0.0, dt_s))
            self.controller.reset()
            return (0.0, 0.0)
        speed = min(self.wp_speed_mps, max(0.1, self.params.get(NAV_SPEED_K) * dist))
        # Turn first, then drive: the speed reference falls with the heading error.
        speed *= max(0.0, math.cos(wrap_pi(bearing - nav.yaw_rad)))
        self.nav_output = NavOutput(bearing, bearing, dist, 0.0, speed - nav.ground_speed_mps)
        return tuple(self.controller.update(nav, bearing, speed, dt_s))


def _build(params: str, home: Home) -> RoverFirmware:
    gains = paramfile.load(AsvGains, PARAMS_DIR, params)
    return RoverFirmware(home, AsvController(gains), top_speed_mps=gains.speed_max_mps)


PROFILE = FirmwareProfile(
    vehicle_class="asv",
    firmware=RoverFirmware,
    modes=RoverMode,
    default_params="medusa",
    build=_build,
)
register(PROFILE)
