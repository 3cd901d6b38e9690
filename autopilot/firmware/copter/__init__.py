"""ArduCopter semantics for the quadcopter: mode numbers, the firmware, its profile.

A moving reference point, limited in speed and acceleration (WPNAV_SPEED, WPNAV_SPEED_UP, WPNAV_SPEED_DN,
WPNAV_ACCEL; ``reference.py``), feeds the position controller, so takeoff, guided position targets,
RTL and LAND fly smooth profiles. Without RC sticks, STABILIZE and ALT_HOLD hold level flight at
zero climb rate. On the ground the rotors idle at MOT_SPIN_ARM once armed and the vehicle disarms
after DISARM_DELAY without a takeoff. The modes live one per module (``mode_*.py``); what several
share (level hold, flying to the reference's goal, the ground) is here, as ArduPilot keeps it in
its Copter ``Mode`` base.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from enum import IntEnum

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.control import RotorSpeedController
from autopilot.control.quad import QuadController, SetpointCache, load_config
from autopilot.firmware.auto import mission_param_specs
from autopilot.firmware.base import Firmware, NavOutput
from autopilot.firmware.commands import ACCEPTED, COMMON, FAILED, CommandHandler
from autopilot.firmware.copter import attitude
from autopilot.firmware.copter.commands import land, takeoff
from autopilot.firmware.copter.failsafe import CopterFailsafes
from autopilot.firmware.copter.mode_althold import ModeAltHold
from autopilot.firmware.copter.mode_auto import ModeAuto
from autopilot.firmware.copter.mode_brake import ModeBrake
from autopilot.firmware.copter.mode_guided import ModeGuided
from autopilot.firmware.copter.mode_land import ModeLand
from autopilot.firmware.copter.mode_loiter import ModeLoiter
from autopilot.firmware.copter.mode_rtl import ModeRTL
from autopilot.firmware.copter.mode_stabilize import ModeStabilize
from autopilot.firmware.copter.pilot import PilotInput
from autopilot.firmware.copter.reference import MovingReference
from autopilot.firmware.mode import Mode
from autopilot.firmware.param_specs import FamilyDefaults, speed_cm
from autopilot.firmware.profiles import FirmwareProfile, SpeedFractionScaling, register
from autopilot.firmware.setpoints import GuidedTarget
from autopilot.geodetic import Home
from autopilot.nav import NavState
from autopilot.parameters import (
    CDEG,
    CM,
    DEG,
    INT8,
    INT16,
    INT32,
    PROJECT_PREFIX,
    ParamSpec,
    gains_from_table,
    gains_param_specs,
    gains_specs,
)
from autopilot.rc import ManualAxes


class CopterMode(IntEnum):
    """ArduCopter's mode numbers (ArduCopter/mode.h), the ones this quadcopter has."""

    STABILIZE = 0
    ALT_HOLD = 2
    AUTO = 3
    GUIDED = 4
    LOITER = 5
    RTL = 6
    LAND = 9
    BRAKE = 17


# Touchdown: below this height, with the vertical speed under this, for this long.
_LANDED_SPEED_MPS = 0.1
_LANDED_ALT_M = 0.5
_LANDED_FOR_S = 1.0

_ALIASES = {
    "velocity_x": "VELX",
    "velocity_y": "VELY",
    "position_x": "POSX",
    "position_y": "POSY",
    "altitude": "ALT",
    "climb_rate": "VZ",
    "roll": "RLL",
    "pitch": "PIT",
    "yaw": "YAW",
    "rate_p": "RATP",
    "rate_q": "RATQ",
    "rate_r": "RATR",
    "position_error_max_m": "POS_EMAX",
}
GAINS_PREFIX = PROJECT_PREFIX[:-1]  # the report's cascade is ours, not ArduPilot's PSC_* / ATC_*
LEAN_PREARM_RAD = math.radians(25.0)  # AP_Arming_Copter: "Leaning" above 25 deg (or ANGLE_MAX)


class CopterFirmware(Firmware):
    """Quadcopter firmware: four rotor speeds [rad/s] from the multirotor cascade."""

    mav_type = mavlink.MAV_TYPE_QUADROTOR
    mode_classes: dict[IntEnum, type[Mode]] = {
        CopterMode.STABILIZE: ModeStabilize,
        CopterMode.ALT_HOLD: ModeAltHold,
        CopterMode.AUTO: ModeAuto,
        CopterMode.GUIDED: ModeGuided,
        CopterMode.LOITER: ModeLoiter,
        CopterMode.RTL: ModeRTL,
        CopterMode.LAND: ModeLand,
        CopterMode.BRAKE: ModeBrake,
    }
    boot_mode = CopterMode.STABILIZE
    guided_mode = CopterMode.GUIDED
    rtl_mode = CopterMode.RTL
    auto_mode = CopterMode.AUTO
    loiter_mode = CopterMode.LOITER  # what MAV_CMD_NAV_LOITER_UNLIM switches to
    land_mode = CopterMode.LAND  # what MAV_CMD_NAV_LAND switches to
    stabilize_mode = CopterMode.STABILIZE
    brake_mode = CopterMode.BRAKE
    wp_speed_param = "WPNAV_SPEED"
    banner_text = "coopsim quad SITL (ArduCopter semantics)"

    def banner(self) -> list[str]:
        return [self.banner_text, "Frame: QUAD/PLUS"]
    # ArduCopter: FLTMODE_CH 5, FLTMODE1..6 STABILIZE, dead zones 20 (roll, pitch, yaw) and 30
    # (throttle), FS_THR_VALUE 975, BATT_LOW_VOLT 10.5, a quad frame, every fence type.
    family = FamilyDefaults("FLTMODE_CH", 5, "FLTMODE", int(CopterMode.STABILIZE),
                            {1: 20, 2: 20, 3: 30, 4: 20}, 975, 10.5, 7, 1, 7)
    # GCS_MAVLINK_Copter::handle_manual_control_axes: y roll, x pitch (reversed), z throttle (0..1000), r yaw.
    manual_axes = ManualAxes(("RCMAP_PITCH", 1000, 2000.0, True), ("RCMAP_ROLL", 1000, 2000.0, False),
                             ("RCMAP_THROTTLE", 0, 1000.0, False), ("RCMAP_YAW", 1000, 2000.0, False),
                             z_min=0)
    failsafe_class = CopterFailsafes
    fence_alt_max = True
    commands: Mapping[int, CommandHandler] = {
        **COMMON,
        mavlink.MAV_CMD_NAV_TAKEOFF: takeoff,  # type: ignore[dict-item]
        mavlink.MAV_CMD_NAV_LAND: land,  # type: ignore[dict-item]
    }
    arm_text = "Arming motors"
    disarm_text = "Disarming motors"
    # ArduCopter reports these in every mode: the attitude is always stabilised, sticks always act.
    base_mode_flags = mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    extra_capabilities = mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET

    def __init__(
        self,
        home: Home,
        controller: RotorSpeedController,
        *,
        max_rotor_radps: float = 925.0,
        hover_rotor_radps: float = 507.0,
        weight_n: float = 0.0,
        thrust_coeff: float = 0.0,
    ) -> None:
        gains = controller.gains
        self._gains_names = gains_specs(GAINS_PREFIX, gains, _ALIASES)
        hover_throttle = (weight_n / (4.0 * thrust_coeff * max_rotor_radps**2)) if weight_n else 0.35
        specs = [
            speed_cm("WPNAV_SPEED", 200, 20, 2000, "horizontal speed of position targets"),
            speed_cm("WPNAV_SPEED_UP", 150, 10, 1000, "climb speed"),
            speed_cm("WPNAV_SPEED_DN", 100, 10, 500, "descent speed"),
            speed_cm("WPNAV_ACCEL", 150, 50, 500, "reference acceleration"),
            ParamSpec("WPNAV_RADIUS", 200, 5, 1000, unit="cm", scale=CM, description="AUTO waypoint radius"),
            ParamSpec(f"{PROJECT_PREFIX}SPEED_MAX", 5.0, 0.1, 20.0, unit="m/s", description="velocity clamp"),
            ParamSpec("LAND_SPEED", 50, 30, 200, ptype=INT16, unit="cm/s", scale=CM,
                      description="final descent speed"),
            ParamSpec("RTL_ALT", 1500, 30, 300_000, ptype=INT32, unit="cm", scale=CM,
                      description="minimum return altitude"),
            ParamSpec("DISARM_DELAY", 10, 0, 127, ptype=INT8, unit="s", description="auto-disarm"),
            ParamSpec("MOT_SPIN_ARM", 0.1, 0.0, 0.3, description="armed idle rotor speed, fraction of max"),
            ParamSpec("MOT_THST_HOVER", round(hover_throttle, 4), 0.125, 0.6875,
                      description="hover throttle (the airframe's, not learned)"),
            ParamSpec("ANGLE_MAX", 4500, 1000, 8000, ptype=INT16, unit="cdeg", scale=CDEG,
                      description="maximum lean angle"),
            ParamSpec("CIRCLE_RADIUS", 1000, 50, 100_000, unit="cm", scale=CM,
                      description="NAV_LOITER_TURNS radius if 0"),
            ParamSpec("AUTO_OPTIONS", 0, 0, 2**31 - 1, ptype=INT32,
                      description="bit 0 arm in AUTO, 1 no throttle"),
            speed_cm("PILOT_SPEED_UP", 250, 50, 500, "ALT_HOLD / LOITER full-stick climb rate"),
            speed_cm("PILOT_SPEED_DN", 0, 0, 500, "... descent rate (0: PILOT_SPEED_UP)"),
            speed_cm("PILOT_ACCEL_Z", 250, 50, 500, "pilot climb-rate acceleration"),
            ParamSpec("THR_DZ", 100, 0, 300, ptype=INT16, description="throttle dead band around the middle"),
            ParamSpec("PILOT_Y_RATE", 202.5, 1.0, 500.0, unit="deg/s", scale=DEG, description="yaw stick"),
            speed_cm("LOIT_SPEED", 500, 20, 3500, "LOITER full-stick speed"),
            ParamSpec("FENCE_ALT_MAX", 100.0, 10.0, 1000.0, unit="m", description="highest above home"),
            *mission_param_specs(),
            *gains_param_specs(GAINS_PREFIX, gains, _ALIASES),
        ]
        super().__init__(home, specs)
        self.controller = controller
        self.setpoints = SetpointCache()
        self.params.watch(PROJECT_PREFIX, self._gains_changed)
        self.max_rotor_radps = max_rotor_radps
        # Full thrust of the four rotors [N]: STABILIZE's throttle is a fraction of it.
        self.thrust_max_n = 4.0 * thrust_coeff * max_rotor_radps**2 if thrust_coeff else 0.0
        self.pilot = PilotInput(self)
        self.hover_rotor_radps = hover_rotor_radps
        self.output_scaling = SpeedFractionScaling(max_rotor_radps)
        self.flying = False
        self.taking_off = False
        self.landing = False
        self.reference = MovingReference()
        self.landed_for_s = 0.0
        self._disarm_timer_s = 0.0
        # ArduCopter's auto_armed: AUTO may lift off the ground (MISSION_START or a takeoff set it; there
        # are no RC sticks here to raise the throttle). Cleared on disarming.
        self.auto_armed = False
        self.speed_up_override_mps: float | None = None  # DO_CHANGE_SPEED climb / descent speeds
        self.speed_dn_override_mps: float | None = None
        self.attitude_sp: attitude.AttitudeSetpoint | None = None  # SET_ATTITUDE_TARGET in GUIDED

    def _gains_changed(self, name: str, value: float) -> None:
        if name not in self._gains_names:
            return
        gains = gains_from_table(self.controller.gains, self._gains_names, self.params)
        self.controller = self.controller.with_gains(gains)

    def system_status(self) -> int:
        if self.failsafes.any_triggered:
            return mavlink.MAV_STATE_CRITICAL  # GCS_MAVLINK_Copter::vehicle_system_status
        return mavlink.MAV_STATE_ACTIVE if self.armed and self.flying else mavlink.MAV_STATE_STANDBY

    def landed_state(self) -> int:
        if not self.flying:
            return mavlink.MAV_LANDED_STATE_ON_GROUND
        if self.taking_off:
            return mavlink.MAV_LANDED_STATE_TAKEOFF
        if self.landing:
            return mavlink.MAV_LANDED_STATE_LANDING
        return mavlink.MAV_LANDED_STATE_IN_AIR

    def vtol_state(self) -> int:
        return mavlink.MAV_VTOL_STATE_MC

    def prearm_failures(self) -> list[str]:
        reasons = super().prearm_failures()
        n = self.nav
        if reasons or self.params.get("ARMING_CHECK") == 0 or n is None:
            return reasons
        if max(abs(n.roll_rad), abs(n.pitch_rad)) > min(LEAN_PREARM_RAD, self.params.get("ANGLE_MAX")):
            reasons.append("Leaning")
        return reasons

    def _may_disarm(self) -> bool:
        return not self.flying

    def _mode_changed(self) -> None:
        self.landing = False
        self.taking_off = False
        self.attitude_sp = None
        self.reference.hold(self.nav)

    def _on_arm(self) -> None:
        self.controller.reset()
        self._disarm_timer_s = 0.0
        self.reference.hold(self.nav)

    def _on_disarm(self) -> None:
        self.flying = self.taking_off = self.landing = False
        self.auto_armed = False
        self.controller.reset()

    def idle_outputs(self) -> tuple[float, ...]:
        return (0.0, 0.0, 0.0, 0.0)

    def _current_a(self, out: tuple[float, ...]) -> float:
        load = sum(w * w for w in out) / (4.0 * self.hover_rotor_radps**2)
        return 0.5 + 12.0 * load

    def _control(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        if not self.flying:
            mode = self.flight_mode
            if mode.runs_on_ground:
                out = mode.update(nav, dt_s)  # AUTO may start its takeoff
                if self.flying:
                    self._disarm_timer_s = 0.0
                    return out
            return self._on_ground(nav, dt_s)
        self._disarm_timer_s = 0.0
        return self.flight_mode.update(nav, dt_s)

    def _on_ground(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        """Armed but not flying: idle rotors; RTL/LAND on the ground disarm; auto-disarm later."""
        if self.flight_mode.disarms_when_landed:
            self.do_disarm("Landed, disarming")
            return self.idle_outputs()
        delay = self.params.get("DISARM_DELAY")
        self._disarm_timer_s += dt_s
        if delay > 0 and self._disarm_timer_s >= delay:
            self.do_disarm("Disarming: no takeoff")
            return self.idle_outputs()
        self.controller.reset()
        w = self.params.get("MOT_SPIN_ARM") * self.max_rotor_radps
        return (w, w, w, w)

    def position_target(self) -> GuidedTarget | None:
        if not self.flying:
            return self.target
        if self.target is not None and not self.target.has_position and self.flight_mode.in_guided_mode:
            return self.target
        ref = self.reference
        g = ref.goal
        return GuidedTarget(self.time_s, g[0], g[1], g[2], yaw_rad=ref.yaw_rad)

    # ---------------------------------------------------------------- speeds, go-to, attitude
    @property
    def speed_up_mps(self) -> float:
        o = self.speed_up_override_mps
        return self.params.get("WPNAV_SPEED_UP") if o is None else o

    @property
    def speed_dn_mps(self) -> float:
        o = self.speed_dn_override_mps
        return self.params.get("WPNAV_SPEED_DN") if o is None else o

    def change_vertical_speed(self, speed_type: int, speed_mps: float) -> int:
        """DO_CHANGE_SPEED of the climb (type 2) or descent (3) speed."""
        if speed_type == mavlink.SPEED_TYPE_CLIMB_SPEED:
            self.speed_up_override_mps = speed_mps
        else:
            self.speed_dn_override_mps = speed_mps
        return ACCEPTED

    def mission_start(self) -> int:
        """MISSION_START: AUTO, allowed to lift off (ArduCopter sets auto_armed), mission started."""
        result = self.set_mode(self.auto_mode)
        if result != ACCEPTED:
            return FAILED
        self.auto_armed = self.armed
        auto = self.auto_runner()
        if self.missions.executor.state.name != "RUNNING" and not auto.waiting_to_start:  # type: ignore[attr-defined]
            auto.waiting_to_start = True  # type: ignore[attr-defined]
        return ACCEPTED

    def reposition(self, north_m: float, east_m: float, down_m: float | None, speed_mps: float | None) -> int:
        """DO_REPOSITION (ArduCopter: the target is checked before the mode changes; param1 unused)."""
        if not (self.armed and self.flying):
            return FAILED
        if not self.flight_mode.in_guided_mode and self.set_mode(self.guided_mode) != ACCEPTED:
            return FAILED
        return ACCEPTED if self.guided_goto(north_m, east_m, down_m) else FAILED

    def guided_change_alt(self, down_m: float) -> None:
        if self.flying:
            g = self.reference.goal
            self.reference.goal = (g[0], g[1], down_m)

    def attitude_target(
        self,
        type_mask: int,
        q: tuple[float, float, float, float],
        rates: tuple[float, float, float],
        thrust: float,
    ) -> bool:
        if not self.flight_mode.in_guided_mode:
            self.say(
                f"Setpoint ignored: not in GUIDED ({self.mode_name})",
                mavlink.MAV_SEVERITY_WARNING,
                key="mode",
            )
            return False
        if not (self.armed and self.flying) or self.nav is None:
            self.say("Setpoint ignored: take off first", mavlink.MAV_SEVERITY_WARNING, key="refused")
            return False
        sp = attitude.decode(self, type_mask, q, rates, thrust)
        if sp is None:
            # ArduCopter's mode_guided.init(): a malformed target stops the vehicle.
            self.say(
                "Setpoint ignored: bad attitude target, stopping", mavlink.MAV_SEVERITY_WARNING, key="att"
            )
            self.attitude_sp = None
            self.target = None
            self.reference.hold(self.nav)
            self.brake_to_stop()
            return False
        self.target = None
        self.attitude_sp = sp
        return True

    # ---------------------------------------------------------------- what the modes share
    def brake_to_stop(self) -> None:
        self.reference.brake_to_stop(self.nav, self.params.get("WPNAV_ACCEL"))

    def landed_check(self, nav: NavState, dt_s: float) -> bool:
        """Touchdown: low, and the vertical speed has died out for a second."""
        if nav.altitude_m < _LANDED_ALT_M and abs(nav.vd_mps) < _LANDED_SPEED_MPS:
            self.landed_for_s += dt_s
        else:
            self.landed_for_s = 0.0
        return self.landed_for_s >= _LANDED_FOR_S

    def pilot_takeoff_or_landed(self, nav: NavState, dt_s: float, climb_mps: float) -> bool:
        """The ground of ALT_HOLD and LOITER: on it, a climb demand takes off (False: fly); flying,
        a second low and still with no climb asked lands (True: idle, the ground logic takes over)."""
        if not self.flying:
            if climb_mps <= 0.0:
                return True
            self.flying = True
            self.landed_for_s = 0.0
            self.reference.hold(nav)
            return False
        if climb_mps <= 0.0 and self.landed_check(nav, dt_s):
            self.flying = False
            return True
        if climb_mps > 0.0:
            self.landed_for_s = 0.0
        return False

    def fly_to_goal(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        """Move the reference toward its goal at WPNAV_SPEED and track it (takeoff, position targets,
        LOITER, BRAKE, RTL's climb and return)."""
        ref = self.reference
        ref.velocity = None
        speed_h = self.wp_speed_mps
        ref.move(
            dt_s,
            self.params.get("WPNAV_ACCEL"),
            speed_h,
            self.speed_up_mps,
            self.speed_dn_mps,
        )
        goal = ref.goal
        if self.taking_off and nav.altitude_m >= 0.95 * -goal[2]:
            self.taking_off = False
        r = ref.point
        dn, de = goal[0] - nav.north_m, goal[1] - nav.east_m
        bearing = math.atan2(de, dn)
        self.nav_output = NavOutput(ref.yaw_rad, bearing, math.hypot(dn, de), nav.down_m - goal[2])
        sp = self.setpoints.make(north_m=r[0], east_m=r[1], down_m=r[2], yaw_rad=ref.yaw_rad)
        return tuple(self.controller.update(nav, sp, dt_s))


def _build(params: str, home: Home) -> CopterFirmware:
    config = load_config(params)
    airframe = config.airframe
    hover = math.sqrt(airframe.weight_n / (4.0 * airframe.thrust_coeff))
    return CopterFirmware(
        home,
        QuadController(config.gains, airframe),
        max_rotor_radps=airframe.rotor_speed_max_radps,
        hover_rotor_radps=hover,
        weight_n=airframe.weight_n,
        thrust_coeff=airframe.thrust_coeff,
    )


PROFILE = FirmwareProfile(
    vehicle_class="quad",
    firmware=CopterFirmware,
    modes=CopterMode,
    default_params="quad",
    build=_build,
)
register(PROFILE)
