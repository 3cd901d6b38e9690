"""The autopilot firmware: modes, arming, pre-arm checks, commands, guided setpoints, timeouts,
RTL / LAND / takeoff, and the inner loops it drives. Pure logic, no I/O.

The MAVLink endpoint calls the command and setpoint methods with decoded fields and reads the
telemetry properties; the SITL runner calls ``update(nav, dt_s)`` every physics step and applies
the actuator commands it returns. Every time is simulation time (``NavState.time_s``), so a run
is repeatable. Semantics follow ArduPilot Rover (boat) and Copter where they are documented
(../shared/reference/mavlink-anchors.md sections 1.2 and 2); the mode numbers are theirs.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.geodetic import Home, geodetic_to_ned
from autopilot.nav import NavState
from autopilot.parameters import ParameterTable, ParamSpec, gains_from_table, gains_param_specs, gains_specs
from autopilot.pid import wrap_pi

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
DENIED = mavlink.MAV_RESULT_DENIED
FAILED = mavlink.MAV_RESULT_FAILED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED

FORCE_MAGIC = 21196  # COMPONENT_ARM_DISARM param2 that skips the checks (ArduPilot, PX4)

# POSITION_TARGET_TYPEMASK bits (set = ignore), mavlink-anchors.md section 2.1.
IGNORE_X, IGNORE_Y, IGNORE_Z = 1, 2, 4
IGNORE_VX, IGNORE_VY, IGNORE_VZ = 8, 16, 32
IGNORE_ACCEL = 64 | 128 | 256
FORCE_SET = 512
IGNORE_YAW, IGNORE_YAW_RATE = 1024, 2048
IGNORE_ALL = 0x0DFF  # every field ignored (FORCE_SET aside): a pure clock tick

# A real vehicle needs GPS lock and EKF convergence before it may arm; SITL's take about this long.
EKF_READY_AFTER_S = 2.0
# Limits beyond which a setpoint is "absurd" for these vehicles, not merely ambitious.
ABSURD_DISTANCE_M = 100_000.0
ABSURD_SPEED_MPS = 100.0
ABSURD_YAW_RATE_RADPS = 20.0
STATUSTEXT_REPEAT_S = 2.0  # the same refusal is reported at most this often (sim time)

# Sensor bits reported in SYS_STATUS: present and enabled always, healthy once the EKF is up.
_SENSORS_BASE = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
)
_SENSOR_GPS = mavlink.MAV_SYS_STATUS_SENSOR_GPS
_SENSOR_AHRS = mavlink.MAV_SYS_STATUS_AHRS
_SENSOR_PREARM = mavlink.MAV_SYS_STATUS_PREARM_CHECK
_SENSOR_Z = mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL


@dataclass(frozen=True, slots=True)
class GuidedTarget:
    """What a guided setpoint asks for, in {G} (NED from home). None = not commanded."""

    received_s: float
    north_m: float | None = None
    east_m: float | None = None
    down_m: float | None = None
    vn_mps: float | None = None
    ve_mps: float | None = None
    vd_mps: float | None = None
    yaw_rad: float | None = None
    yaw_rate_radps: float | None = None

    @property
    def has_position(self) -> bool:
        return self.north_m is not None

    @property
    def has_velocity(self) -> bool:
        return self.vn_mps is not None

    @property
    def times_out(self) -> bool:
        """Velocity, heading and rate targets expire after GUID_TIMEOUT; position targets persist."""
        return not self.has_position

    def type_mask(self) -> int:
        mask = IGNORE_ACCEL
        if self.north_m is None:
            mask |= IGNORE_X | IGNORE_Y
        if self.down_m is None:
            mask |= IGNORE_Z
        if self.vn_mps is None:
            mask |= IGNORE_VX | IGNORE_VY
        if self.vd_mps is None:
            mask |= IGNORE_VZ
        if self.yaw_rad is None:
            mask |= IGNORE_YAW
        if self.yaw_rate_radps is None:
            mask |= IGNORE_YAW_RATE
        return mask


@dataclass(frozen=True, slots=True)
class NavOutput:
    """What NAV_CONTROLLER_OUTPUT reports: the guidance the firmware is following."""

    nav_bearing_rad: float = 0.0
    target_bearing_rad: float = 0.0
    wp_dist_m: float = 0.0
    alt_error_m: float = 0.0
    speed_error_mps: float = 0.0


def _common_specs() -> list[ParamSpec]:
    specs = [
        ParamSpec("GUID_TIMEOUT", 3.0, 0.1, 5.0, description="s without a velocity setpoint before stopping"),
        ParamSpec("ARMING_CHECK", 1, 0, 1, integer=True, description="1 = run pre-arm checks, 0 = skip"),
        ParamSpec("BATT_CAPACITY", 5000, 100, 100_000, integer=True, description="battery capacity, mAh"),
    ]
    # Stream rates per link and group, Hz (ArduPilot SRn_; see mavlink_endpoint.STREAM_GROUPS).
    defaults = {"EXT_STAT": 2, "RC_CHAN": 2, "POSITION": 10, "EXTRA1": 10, "EXTRA2": 4, "EXTRA3": 1}
    for link in range(4):
        for group, hz in defaults.items():
            specs.append(
                ParamSpec(
                    f"SR{link}_{group}",
                    hz,
                    0,
                    50,
                    integer=True,
                    description=f"link {link} {group} stream rate, Hz",
                )
            )
    return specs


class Firmware:
    """What every vehicle class shares. Subclasses set the mode table and the control laws."""

    kind = ""
    mav_type = mavlink.MAV_TYPE_GENERIC
    modes: dict[int, str] = {}
    armable_modes: frozenset[int] = frozenset()
    position_modes: frozenset[int] = frozenset()  # need a position estimate to enter
    guided_mode = 0
    loiter_mode = 0
    rtl_mode = 0
    boot_mode = 0

    def __init__(self, home: Home, extra_specs: list[ParamSpec]) -> None:
        self.home = home
        self.params = ParameterTable(_common_specs() + extra_specs)
        self.armed = False
        self.mode = self.boot_mode
        self.time_s = 0.0
        self.nav: NavState | None = None
        self.target: GuidedTarget | None = None
        self.nav_output = NavOutput()
        self.speed_override_mps: float | None = None  # DO_CHANGE_SPEED
        self.outbox: list[tuple[int, str]] = []  # (MAV_SEVERITY, text) for STATUSTEXT
        self.events: list[str] = []  # "home" when home is set (the endpoint sends HOME_POSITION)
        self._last_text_s: dict[str, float] = {}
        self._ekf_was_ready = False
        self.battery_consumed_mah = 0.0
        self.battery_current_a = 0.0
        self.actuators: tuple[float, ...] = ()

    # ---------------------------------------------------------------- messages
    def say(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO, *, key: str | None = None) -> None:
        """Queue a STATUSTEXT; with ``key`` it is rate-limited to one per STATUSTEXT_REPEAT_S."""
        if key is not None:
            last = self._last_text_s.get(key)
            if last is not None and self.time_s - last < STATUSTEXT_REPEAT_S:
                return
            self._last_text_s[key] = self.time_s
        self.outbox.append((severity, text[:50]))

    # ---------------------------------------------------------------- state
    @property
    def ekf_ready(self) -> bool:
        return self.time_s >= EKF_READY_AFTER_S and self._nav_finite()

    def _nav_finite(self) -> bool:
        n = self.nav
        if n is None:
            return False
        # Called every physics step: a chain of calls, not a generator (a third of the cost).
        isfinite = math.isfinite
        return (
            isfinite(n.north_m)
            and isfinite(n.east_m)
            and isfinite(n.down_m)
            and isfinite(n.vn_mps)
            and isfinite(n.ve_mps)
            and isfinite(n.vd_mps)
            and isfinite(n.roll_rad)
            and isfinite(n.pitch_rad)
            and isfinite(n.yaw_rad)
        )

    def prearm_failures(self) -> list[str]:
        """Reasons the vehicle may not arm now; empty when ready."""
        if self.params.get("ARMING_CHECK") == 0:
            return []
        reasons = []
        if self.nav is not None and not self._nav_finite():
            reasons.append("navigation state not finite")
        elif not self.ekf_ready:
            reasons.append("EKF not ready (waiting for GPS)")
        if self.mode not in self.armable_modes:
            reasons.append("Mode not armable")
        return reasons

    @property
    def mode_name(self) -> str:
        return self.modes.get(self.mode, str(self.mode))

    def base_mode(self) -> int:
        flags = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            flags |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        return flags

    def system_status(self) -> int:
        return mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY

    def landed_state(self) -> int:
        return mavlink.MAV_LANDED_STATE_ON_GROUND

    def vtol_state(self) -> int:
        return mavlink.MAV_VTOL_STATE_UNDEFINED

    def sensors(self) -> tuple[int, int, int]:
        """SYS_STATUS (present, enabled, health) bitmasks."""
        present = _SENSORS_BASE | _SENSOR_GPS | _SENSOR_AHRS | _SENSOR_PREARM | _SENSOR_Z
        health = _SENSORS_BASE | _SENSOR_Z
        if self.ekf_ready:
            health |= _SENSOR_GPS | _SENSOR_AHRS
        if not self.prearm_failures():
            health |= _SENSOR_PREARM
        return present, present, health

    def battery(self) -> tuple[float, float, int]:
        """(voltage_v, current_a, remaining_pct) of a 4S pack drained by the actuator effort."""
        capacity = self.params.get("BATT_CAPACITY")
        remaining = max(0.0, 1.0 - self.battery_consumed_mah / capacity)
        voltage = 4 * (3.5 + 0.7 * remaining)  # cells from 4.2 V full to 3.5 V empty
        return voltage, self.battery_current_a, int(round(100 * remaining))

    # ---------------------------------------------------------------- arming and modes
    def arm(self, force: bool = False) -> int:
        if self.armed:
            return ACCEPTED
        if not force:
            failures = self.prearm_failures()
            if failures:
                for reason in failures:
                    self.say(f"PreArm: {reason}", mavlink.MAV_SEVERITY_CRITICAL)
                return FAILED
        self.armed = True
        self._on_arm()
        self.say("Arming motors" if self.kind == "quad" else "Throttle armed")
        return ACCEPTED

    def disarm(self, force: bool = False) -> int:
        if not self.armed:
            return ACCEPTED
        if not force and not self._may_disarm():
            self.say("Disarm refused: vehicle is flying", mavlink.MAV_SEVERITY_CRITICAL)
            return FAILED
        self._do_disarm("Disarming motors" if self.kind == "quad" else "Throttle disarmed")
        return ACCEPTED

    def _do_disarm(self, text: str) -> None:
        self.armed = False
        self._on_disarm()
        self.say(text)

    def _may_disarm(self) -> bool:
        return True

    def _on_arm(self) -> None:
        pass

    def _on_disarm(self) -> None:
        pass

    def set_mode(self, mode: int) -> int:
        if mode not in self.modes:
            self.say(f"Unknown mode {mode}", mavlink.MAV_SEVERITY_WARNING)
            return FAILED
        if mode in self.position_modes and not self.ekf_ready:
            self.say(
                f"Mode change to {self.modes[mode]} failed: requires position", mavlink.MAV_SEVERITY_WARNING
            )
            return FAILED
        reason = self._mode_refusal(mode)
        if reason:
            self.say(f"Mode change to {self.modes[mode]} failed: {reason}", mavlink.MAV_SEVERITY_WARNING)
            return FAILED
        if mode != self.mode:
            self.mode = mode
            self.target = None
            self._on_mode(mode)
        return ACCEPTED

    def _mode_refusal(self, mode: int) -> str:
        return ""

    def _on_mode(self, mode: int) -> None:
        pass

    # ---------------------------------------------------------------- commands
    def command(self, cmd: int, p: tuple[float, ...], frame: int | None = None) -> int:
        """Handle COMMAND_LONG (``frame`` None) or COMMAND_INT; returns the MAV_RESULT."""
        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            force = p[1] == FORCE_MAGIC
            if p[0] == 1:
                return self.arm(force)
            if p[0] == 0:
                return self.disarm(force)
            return DENIED
        if cmd == mavlink.MAV_CMD_DO_SET_MODE:
            if not math.isfinite(p[0]) or not math.isfinite(p[1]):
                return DENIED
            if not int(p[0]) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return DENIED
            return self.set_mode(int(p[1]))
        if cmd == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return self.set_mode(self.rtl_mode)
        if cmd == mavlink.MAV_CMD_DO_CHANGE_SPEED:
            speed = p[1]
            if speed == -1:  # "no change" in the spec
                return ACCEPTED
            if not math.isfinite(speed) or speed <= 0 or speed > self.params.get("SPEED_MAX"):
                return DENIED
            self.speed_override_mps = float(speed)
            return ACCEPTED
        return self._vehicle_command(cmd, p, frame)

    def _vehicle_command(self, cmd: int, p: tuple[float, ...], frame: int | None) -> int:
        return UNSUPPORTED

    @property
    def wp_speed_mps(self) -> float:
        """Speed for position targets and RTL: WP_SPEED unless DO_CHANGE_SPEED set one."""
        if self.speed_override_mps is not None:
            return min(self.speed_override_mps, self.params.get("SPEED_MAX"))
        return self.params.get("WP_SPEED")

    # ---------------------------------------------------------------- setpoints
    def setpoint_local(
        self,
        frame: int,
        type_mask: int,
        pos: tuple[float, float, float],
        vel: tuple[float, float, float],
        yaw: float,
        yaw_rate: float,
    ) -> bool:
        """SET_POSITION_TARGET_LOCAL_NED. Returns True when the target was taken."""
        if frame in (mavlink.MAV_FRAME_LOCAL_NED,):
            return self._setpoint(type_mask, pos, vel, yaw, yaw_rate, offset=None, body=False)
        if frame == mavlink.MAV_FRAME_LOCAL_OFFSET_NED:
            return self._setpoint(type_mask, pos, vel, yaw, yaw_rate, offset=True, body=False)
        if frame == mavlink.MAV_FRAME_BODY_NED:
            return self._setpoint(type_mask, pos, vel, yaw, yaw_rate, offset=None, body=True)
        if frame == mavlink.MAV_FRAME_BODY_OFFSET_NED:
            return self._setpoint(type_mask, pos, vel, yaw, yaw_rate, offset=True, body=True)
        self.say(f"Guided: frame {frame} not supported", mavlink.MAV_SEVERITY_WARNING, key="frame")
        return False

    def setpoint_global(
        self,
        frame: int,
        type_mask: int,
        lat_int: int,
        lon_int: int,
        alt_m: float,
        vel: tuple[float, float, float],
        yaw: float,
        yaw_rate: float,
    ) -> bool:
        """SET_POSITION_TARGET_GLOBAL_INT (lat/lon in 1e-7 degrees)."""
        relative = {
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
            mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
        }
        absolute = {mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT}
        if frame not in relative | absolute:
            self.say(f"Guided: frame {frame} not supported", mavlink.MAV_SEVERITY_WARNING, key="frame")
            return False
        pos = (math.nan, math.nan, math.nan)
        if (type_mask & (IGNORE_X | IGNORE_Y | IGNORE_Z)) != (IGNORE_X | IGNORE_Y | IGNORE_Z):
            lat, lon = lat_int * 1e-7, lon_int * 1e-7
            if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0) or not math.isfinite(alt_m):
                self.say("Guided: bad lat/lon target ignored", mavlink.MAV_SEVERITY_WARNING, key="absurd")
                return False
            amsl = alt_m + self.home.alt_m if frame in relative else alt_m
            pos = geodetic_to_ned(self.home, lat, lon, amsl)
        return self._setpoint(type_mask, pos, vel, yaw, yaw_rate, offset=None, body=False)

    def _setpoint(
        self,
        mask: int,
        pos: tuple[float, float, float],
        vel: tuple[float, float, float],
        yaw: float,
        yaw_rate: float,
        *,
        offset: bool | None,
        body: bool,
    ) -> bool:
        if self.mode != self.guided_mode:
            self.say(
                f"Setpoint ignored: not in GUIDED ({self.mode_name})",
                mavlink.MAV_SEVERITY_WARNING,
                key="mode",
            )
            return False
        use_x, use_y, use_z = not mask & IGNORE_X, not mask & IGNORE_Y, not mask & IGNORE_Z
        use_v = not mask & IGNORE_VX or not mask & IGNORE_VY
        use_vz = not mask & IGNORE_VZ
        use_yaw, use_rate = not mask & IGNORE_YAW, not mask & IGNORE_YAW_RATE
        if use_x != use_y:
            self.say("Setpoint ignored: x and y must come together", mavlink.MAV_SEVERITY_WARNING, key="mask")
            return False
        used = [
            c
            for c, u in (
                (pos[0], use_x),
                (pos[1], use_y),
                (pos[2], use_z),
                (vel[0], use_v),
                (vel[1], use_v),
                (vel[2], use_vz),
                (yaw, use_yaw),
                (yaw_rate, use_rate),
            )
            if u
        ]
        if not used:
            self.say("Setpoint ignored: no usable field", mavlink.MAV_SEVERITY_WARNING, key="mask")
            return False
        if not all(math.isfinite(c) for c in used):
            self.say("Setpoint ignored: non-finite value", mavlink.MAV_SEVERITY_WARNING, key="nan")
            return False
        if (
            use_x
            and max(abs(pos[0]), abs(pos[1])) > ABSURD_DISTANCE_M
            or use_z
            and abs(pos[2]) > ABSURD_DISTANCE_M
            or use_v
            and math.hypot(vel[0], vel[1]) > ABSURD_SPEED_MPS
            or use_vz
            and abs(vel[2]) > ABSURD_SPEED_MPS
            or use_rate
            and abs(yaw_rate) > ABSURD_YAW_RATE_RADPS
        ):
            self.say("Setpoint ignored: absurd value", mavlink.MAV_SEVERITY_WARNING, key="absurd")
            return False
        nav = self.nav
        if nav is None:
            return False
        c, s = math.cos(nav.yaw_rad), math.sin(nav.yaw_rad)
        north = east = down = vn = ve = vd = None
        if use_x:
            x, y = pos[0], pos[1]
            if body:
                x, y = c * x - s * y, s * x + c * y
            if offset:
                x, y = nav.north_m + x, nav.east_m + y
            north, east = x, y
        if use_z:
            down = pos[2] + (nav.down_m if offset else 0.0)
        if use_v:
            vx, vy = vel[0], vel[1]
            if body:
                vx, vy = c * vx - s * vy, s * vx + c * vy
            vn, ve = vx, vy
        if use_vz:
            vd = vel[2]
        target = GuidedTarget(
            received_s=self.time_s,
            north_m=north,
            east_m=east,
            down_m=down,
            vn_mps=vn,
            ve_mps=ve,
            vd_mps=vd,
            yaw_rad=wrap_pi(yaw) if use_yaw else None,
            yaw_rate_radps=yaw_rate if use_rate and not use_yaw else None,
        )
        reason = self._target_refusal(target)
        if reason:
            self.say(f"Setpoint ignored: {reason}", mavlink.MAV_SEVERITY_WARNING, key="refused")
            return False
        self.target = target
        self._on_target(target)
        return True

    def _target_refusal(self, target: GuidedTarget) -> str:
        return ""

    def _on_target(self, target: GuidedTarget) -> None:
        pass

    # ---------------------------------------------------------------- main loop
    def observe(self, nav: NavState) -> None:
        """Take the estimator's state without running the control loops (telemetry between steps)."""
        self.nav = nav
        self.time_s = nav.time_s

    def update(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        """One control step with the estimator's ``nav``; returns the actuator commands."""
        self.nav = nav
        self.time_s = nav.time_s
        if not self._ekf_was_ready and self.ekf_ready:
            self._ekf_was_ready = True
            self.events.append("home")
            self.say("EKF3 IMU0 is using GPS")
        if not self._nav_finite():
            out = self._idle_outputs()
        else:
            if (
                self.target is not None
                and self.target.times_out
                and self.mode == self.guided_mode
                and self.time_s - self.target.received_s > self.params.get("GUID_TIMEOUT")
            ):
                self._guided_timeout()
            out = self._control(nav, dt_s) if self.armed else self._idle_outputs()
        self.actuators = out
        self.battery_current_a = self._current_a(out)
        self.battery_consumed_mah += self.battery_current_a * dt_s / 3.6
        return out

    def _guided_timeout(self) -> None:
        raise NotImplementedError

    def _control(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        raise NotImplementedError

    def _idle_outputs(self) -> tuple[float, ...]:
        raise NotImplementedError

    def _current_a(self, out: tuple[float, ...]) -> float:
        return 0.0

    def position_target(self) -> GuidedTarget | None:
        """The target POSITION_TARGET_LOCAL_NED reports (None = nothing commanded)."""
        return self.target


# ==================================================================== ASV (ArduPilot Rover, boat)
_ASV_STOPPED_MPS = 0.05  # station keeping: below this the thrusters rest
ROVER_MODES = {0: "MANUAL", 4: "HOLD", 5: "LOITER", 10: "AUTO", 11: "RTL", 15: "GUIDED"}


class AsvFirmware(Firmware):
    """Boat firmware (ArduPilot Rover semantics). HOLD stops the thrusters; LOITER and the end of
    RTL keep station (drive back when pushed beyond LOIT_RADIUS); GUIDED takes velocity, heading,
    turn-rate or position targets; a velocity/heading target older than GUID_TIMEOUT falls back
    to LOITER (mavlink-anchors.md 2.3)."""

    kind = "asv"
    mav_type = mavlink.MAV_TYPE_SURFACE_BOAT
    modes = ROVER_MODES
    armable_modes = frozenset({0, 4, 5, 15})
    position_modes = frozenset({5, 10, 11, 15})
    guided_mode, loiter_mode, rtl_mode, boot_mode = 15, 5, 11, 4

    def __init__(
        self, home: Home, gains: Any, make_controller: Callable[[Any], Any], *, top_speed_mps: float = 1.5
    ) -> None:
        self._gains_names = gains_specs("ATC", gains, _ASV_ALIASES)
        specs = [
            ParamSpec("WP_SPEED", 0.5, 0.05, top_speed_mps, description="guided position / RTL speed, m/s"),
            ParamSpec("SPEED_MAX", top_speed_mps, 0.05, 5.0, description="velocity setpoint clamp, m/s"),
            ParamSpec("WP_RADIUS", 1.0, 0.1, 50.0, description="arrival radius, m"),
            ParamSpec("LOIT_RADIUS", 2.0, 0.2, 100.0, description="station-keeping radius, m"),
            ParamSpec("NAV_SPEED_K", 0.3, 0.01, 10.0, description="approach speed per metre to go, 1/s"),
            *gains_param_specs("ATC", gains, _ASV_ALIASES),
        ]
        super().__init__(home, specs)
        self._gains = gains
        self._make_controller = make_controller
        self.controller = make_controller(gains)
        self.params.watch("ATC_", self._gains_changed)
        self.hold_point: tuple[float, float] | None = None
        self._holding = False
        self._heading_ref: float | None = None

    def _gains_changed(self, name: str, value: float) -> None:
        gains = gains_from_table(self._gains, self._gains_names, self.params)
        controller = self._make_controller(gains)  # raises ValueError if the gains are refused
        self._gains, self.controller = gains, controller

    def base_mode(self) -> int:
        flags = super().base_mode()
        if self.mode in (5, 10, 11, 15):
            flags |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
        if self.mode == 0:
            flags |= mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        return flags

    def system_status(self) -> int:
        if not self.armed or self.mode == 4:
            return mavlink.MAV_STATE_STANDBY
        return mavlink.MAV_STATE_ACTIVE

    def _mode_refusal(self, mode: int) -> str:
        if mode == 10:
            return "no mission"
        return ""

    def _here(self) -> tuple[float, float]:
        n = self.nav
        return (n.north_m, n.east_m) if n is not None else (0.0, 0.0)

    def _on_mode(self, mode: int) -> None:
        self._holding = False
        self._heading_ref = None
        self.controller.reset()
        if mode in (5, 15):  # entering GUIDED on a boat starts Loiter
            self.hold_point = self._here()
        elif mode == 11:
            self.hold_point = (0.0, 0.0)
        else:
            self.hold_point = None

    def _on_arm(self) -> None:
        self.controller.reset()
        if self.mode in (5, 15) and self.target is None:
            self.hold_point = self._here()

    def _on_target(self, target: GuidedTarget) -> None:
        if target.has_position:
            if self.hold_point != (target.north_m, target.east_m):
                self._holding = False
            self.hold_point = (target.north_m, target.east_m)  # type: ignore[assignment]
        else:
            self.hold_point = None
            if target.yaw_rate_radps is not None and self._heading_ref is None and self.nav is not None:
                self._heading_ref = self.nav.yaw_rad

    def _guided_timeout(self) -> None:
        timeout = self.params.get("GUID_TIMEOUT")
        self.say(
            f"Guided: target not received last {timeout:g} secs, loitering", mavlink.MAV_SEVERITY_WARNING
        )
        self.set_mode(self.loiter_mode)

    def _idle_outputs(self) -> tuple[float, ...]:
        return (0.0, 0.0)

    def _current_a(self, out: tuple[float, ...]) -> float:
        return 0.5 + 10.0 * (abs(out[0]) + abs(out[1])) / 200.0

    def _control(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        if self.mode in (0, 4):  # MANUAL without RC sticks, HOLD: thrusters off
            self.nav_output = NavOutput(nav.yaw_rad, nav.yaw_rad)
            self.controller.reset()
            return (0.0, 0.0)
        t = self.target if self.mode == self.guided_mode else None
        if t is not None and not t.has_position:
            return self._velocity_control(nav, t, dt_s)
        if self.hold_point is None:
            self.hold_point = (nav.north_m, nav.east_m)
        return self._station(nav, self.hold_point, dt_s)

    def _velocity_control(self, nav: NavState, t: GuidedTarget, dt_s: float) -> tuple[float, ...]:
        speed = 0.0
        heading = self._heading_ref if self._heading_ref is not None else nav.yaw_rad
        if t.has_velocity:
            # ArduPilot Rover: speed = |(vx, vy)|, heading = atan2(vy, vx) unless a yaw is given.
            speed = min(math.hypot(t.vn_mps, t.ve_mps), self.params.get("SPEED_MAX"))  # type: ignore[arg-type]
            if speed > 1e-3:
                heading = math.atan2(t.ve_mps, t.vn_mps)  # type: ignore[arg-type]
        if t.yaw_rad is not None:
            heading = t.yaw_rad
        elif t.yaw_rate_radps is not None:
            heading = wrap_pi(heading + t.yaw_rate_radps * dt_s)
        self._heading_ref = heading
        self.nav_output = NavOutput(heading, heading, 0.0, 0.0, speed - nav.ground_speed_mps)
        return tuple(self.controller.update(nav, heading, speed, dt_s))

    def _station(self, nav: NavState, point: tuple[float, float], dt_s: float) -> tuple[float, ...]:
        """Go to ``point`` and keep station there: drift freely inside LOIT_RADIUS, drive back
        (to within WP_RADIUS) when pushed outside it."""
        dn, de = point[0] - nav.north_m, point[1] - nav.east_m
        dist = math.hypot(dn, de)
        if self._holding and dist > self.params.get("LOIT_RADIUS"):
            self._holding = False
        elif not self._holding and dist < self.params.get("WP_RADIUS"):
            self._holding = True
            self.controller.reset()
        bearing = math.atan2(de, dn) if dist > 1e-6 else nav.yaw_rad
        if self._holding:
            self.nav_output = NavOutput(nav.yaw_rad, bearing, dist)
            if nav.ground_speed_mps > _ASV_STOPPED_MPS:
                # Brake (the speed loop reverses the thrusters) instead of coasting out of the circle.
                return tuple(self.controller.update(nav, nav.yaw_rad, 0.0, dt_s))
            self.controller.reset()
            return (0.0, 0.0)
        speed = min(self.wp_speed_mps, max(0.1, self.params.get("NAV_SPEED_K") * dist))
        # Turn first, then drive: the speed reference falls with the heading error.
        speed *= max(0.0, math.cos(wrap_pi(bearing - nav.yaw_rad)))
        self.nav_output = NavOutput(bearing, bearing, dist, 0.0, speed - nav.ground_speed_mps)
        return tuple(self.controller.update(nav, bearing, speed, dt_s))

    def position_target(self) -> GuidedTarget | None:
        if self.target is not None and self.mode == self.guided_mode:
            return self.target
        if self.hold_point is not None and self.mode in (5, 11, 15):
            return GuidedTarget(self.time_s, self.hold_point[0], self.hold_point[1])
        return None


_ASV_ALIASES = {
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
}


# ==================================================================== Quadcopter (ArduCopter)
COPTER_MODES = {
    0: "STABILIZE",
    2: "ALT_HOLD",
    3: "AUTO",
    4: "GUIDED",
    5: "LOITER",
    6: "RTL",
    9: "LAND",
    17: "BRAKE",
}
_LANDED_SPEED_MPS = 0.1
_LANDED_ALT_M = 0.5
_LANDED_FOR_S = 1.0


class QuadFirmware(Firmware):
    """Quadcopter firmware (ArduCopter semantics). A moving reference point, limited in speed and
    acceleration (WP_SPEED, WP_SPEED_UP, WP_SPEED_DN, WP_ACCEL), feeds the position controller,
    so takeoff, guided position targets, RTL and LAND fly smooth profiles. Without RC sticks,
    STABILIZE and ALT_HOLD hold level flight at zero climb rate."""

    kind = "quad"
    mav_type = mavlink.MAV_TYPE_QUADROTOR
    modes = COPTER_MODES
    armable_modes = frozenset({0, 2, 4, 5})
    position_modes = frozenset({3, 4, 5, 6, 17})
    guided_mode, loiter_mode, rtl_mode, boot_mode = 4, 5, 6, 0

    def __init__(
        self,
        home: Home,
        gains: Any,
        make_controller: Callable[[Any], Any],
        make_setpoint: Callable[..., Any],
        *,
        max_rotor_radps: float = 925.0,
        hover_rotor_radps: float = 507.0,
    ) -> None:
        self._gains_names = gains_specs("PSC", gains, _QUAD_ALIASES)
        specs = [
            ParamSpec("WP_SPEED", 2.0, 0.1, 15.0, description="horizontal speed of position targets, m/s"),
            ParamSpec("WP_SPEED_UP", 1.5, 0.1, 5.0, description="climb speed, m/s"),
            ParamSpec("WP_SPEED_DN", 1.0, 0.1, 5.0, description="descent speed, m/s"),
            ParamSpec("WP_ACCEL", 1.5, 0.1, 10.0, description="reference acceleration, m/s^2"),
            ParamSpec("SPEED_MAX", 5.0, 0.1, 20.0, description="velocity setpoint clamp, m/s"),
            ParamSpec("LAND_SPEED", 0.5, 0.1, 3.0, description="final descent speed, m/s"),
            ParamSpec("RTL_ALT", 15.0, 1.0, 300.0, description="minimum return altitude, m"),
            ParamSpec("DISARM_DELAY", 10, 0, 127, integer=True, description="auto-disarm when landed, s"),
            ParamSpec("MOT_SPIN_ARM", 0.1, 0.0, 0.3, description="armed idle rotor speed, fraction of max"),
            ParamSpec("ANGLE_MAX", 45.0, 10.0, 80.0, description="pre-arm leaning limit, deg"),
            *gains_param_specs("PSC", gains, _QUAD_ALIASES),
        ]
        super().__init__(home, specs)
        self._gains = gains
        self._make_controller = make_controller
        self._make_setpoint = make_setpoint
        self.controller = make_controller(gains)
        self.params.watch("PSC_", self._gains_changed)
        self.max_rotor_radps = max_rotor_radps
        self.hover_rotor_radps = hover_rotor_radps
        self.flying = False
        self.taking_off = False
        self.landing = False
        self._rtl_phase = ""
        self._goal: tuple[float, float, float] = (0.0, 0.0, 0.0)  # where the reference is heading
        self._ref: list[float] = [0.0, 0.0, 0.0]  # the moving reference point (n, e, d)
        self._ref_speed_h = 0.0
        self._ref_speed_v = 0.0
        self._yaw_ref = 0.0
        self._landed_for_s = 0.0
        self._disarm_timer_s = 0.0
        self._vel_ref: tuple[float, float] | None = None  # slewed velocity command (velocity targets)

    def _gains_changed(self, name: str, value: float) -> None:
        gains = gains_from_table(self._gains, self._gains_names, self.params)
        controller = self._make_controller(gains)
        self._gains, self.controller = gains, controller

    def base_mode(self) -> int:
        flags = (
            super().base_mode()
            | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
            | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        )
        if self.mode in (3, 4, 5, 6, 9, 17):
            flags |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
        return flags

    def system_status(self) -> int:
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
        if max(abs(n.roll_rad), abs(n.pitch_rad)) > math.radians(min(25.0, self.params.get("ANGLE_MAX"))):
            reasons.append("Leaning")
        return reasons

    def _may_disarm(self) -> bool:
        return not self.flying

    def _mode_refusal(self, mode: int) -> str:
        if mode == 3:
            return "no mission"
        return ""

    # ---------------------------------------------------------------- reference shaping
    def _hold_here(self) -> None:
        n = self.nav
        if n is None:
            return
        self._ref = [n.north_m, n.east_m, n.down_m]
        self._goal = (n.north_m, n.east_m, n.down_m)
        self._ref_speed_h = self._ref_speed_v = 0.0
        self._yaw_ref = n.yaw_rad

    def _move_reference(self, dt_s: float, speed_h: float, speed_up: float, speed_dn: float) -> None:
        """Move the reference toward the goal: trapezoidal speed profile per axis group."""
        accel = self.params.get("WP_ACCEL")
        r, g = self._ref, self._goal
        dn, de, dd = g[0] - r[0], g[1] - r[1], g[2] - r[2]
        dist_h = math.hypot(dn, de)
        want = min(speed_h, math.sqrt(2.0 * accel * dist_h))
        self._ref_speed_h = min(want, self._ref_speed_h + accel * dt_s)
        step = min(dist_h, self._ref_speed_h * dt_s)
        if dist_h > 1e-9:
            r[0] += dn / dist_h * step
            r[1] += de / dist_h * step
        vmax = speed_dn if dd > 0 else speed_up
        want_v = min(vmax, math.sqrt(2.0 * accel * abs(dd)))
        self._ref_speed_v = min(want_v, self._ref_speed_v + accel * dt_s)
        step_v = min(abs(dd), self._ref_speed_v * dt_s)
        r[2] += math.copysign(step_v, dd)

    def _reference_reached(self) -> bool:
        r, g = self._ref, self._goal
        return abs(r[0] - g[0]) + abs(r[1] - g[1]) + abs(r[2] - g[2]) < 1e-6

    # ---------------------------------------------------------------- commands
    def _vehicle_command(self, cmd: int, p: tuple[float, ...], frame: int | None) -> int:
        if cmd == mavlink.MAV_CMD_NAV_TAKEOFF:
            if frame is not None and frame not in (
                mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            ):
                return DENIED
            alt = p[6]
            if not math.isfinite(alt) or not 0.0 < alt <= 1000.0:
                self.say("Takeoff: altitude must be in (0, 1000] m", mavlink.MAV_SEVERITY_WARNING)
                return DENIED
            if self.mode != self.guided_mode:
                self.say("Takeoff: mode must be GUIDED", mavlink.MAV_SEVERITY_WARNING)
                return FAILED
            if not self.armed:
                self.say("Takeoff: not armed", mavlink.MAV_SEVERITY_WARNING)
                return FAILED
            if self.flying:
                self.say("Takeoff: already flying", mavlink.MAV_SEVERITY_WARNING)
                return FAILED
            self._hold_here()
            self._goal = (self._ref[0], self._ref[1], -alt)
            self.flying = self.taking_off = True
            self.target = None
            self.say(f"Takeoff to {alt:g} m")
            return ACCEPTED
        if cmd == mavlink.MAV_CMD_NAV_LAND:
            return self.set_mode(9)
        return UNSUPPORTED

    def _on_arm(self) -> None:
        self.controller.reset()
        self._disarm_timer_s = 0.0
        self._hold_here()

    def _on_disarm(self) -> None:
        self.flying = self.taking_off = self.landing = False
        self.controller.reset()

    def _on_mode(self, mode: int) -> None:
        self.landing = False
        self.taking_off = False
        self._hold_here()
        if mode in (4, 5, 17):  # GUIDED (no target yet), LOITER, BRAKE: stop at WP_ACCEL and hold
            self._brake_to_stop()
        if mode == 6:
            self._rtl_phase = "climb"
        elif mode == 9:
            self.landing = self.flying
            self._landed_for_s = 0.0

    def _target_refusal(self, target: GuidedTarget) -> str:
        if not (self.armed and self.flying):
            return "take off first"
        return ""

    def _on_target(self, target: GuidedTarget) -> None:
        self.taking_off = False
        n = self.nav
        assert n is not None
        if target.has_position:
            down = target.down_m if target.down_m is not None else self._goal[2]
            self._goal = (target.north_m, target.east_m, down)  # type: ignore[assignment]
        elif target.down_m is not None:
            self._goal = (self._ref[0], self._ref[1], target.down_m)
        if target.yaw_rad is not None:
            self._yaw_ref = target.yaw_rad

    def _guided_timeout(self) -> None:
        timeout = self.params.get("GUID_TIMEOUT")
        self.say(f"Guided: target not received last {timeout:g} secs, stopping", mavlink.MAV_SEVERITY_WARNING)
        self.target = None
        self._hold_here()
        self._brake_to_stop()

    def _brake_to_stop(self) -> None:
        """Stop from the current speed instead of on the spot: the reference decelerates at
        WP_ACCEL to where the vehicle can stop, and holds there."""
        n = self.nav
        if n is not None:
            accel = self.params.get("WP_ACCEL")
            v = n.ground_speed_mps
            if v > 1e-3:
                s = v * v / (2.0 * accel)
                self._goal = (n.north_m + n.vn_mps / v * s, n.east_m + n.ve_mps / v * s, n.down_m)
                self._ref_speed_h = v

    # ---------------------------------------------------------------- control
    def _idle_outputs(self) -> tuple[float, ...]:
        return (0.0, 0.0, 0.0, 0.0)

    def _current_a(self, out: tuple[float, ...]) -> float:
        load = sum(w * w for w in out) / (4.0 * self.hover_rotor_radps**2)
        return 0.5 + 12.0 * load

    def _landed_check(self, nav: NavState, dt_s: float) -> bool:
        """Touchdown: low, and the vertical speed has died out for a second."""
        if nav.altitude_m < _LANDED_ALT_M and abs(nav.vd_mps) < _LANDED_SPEED_MPS:
            self._landed_for_s += dt_s
        else:
            self._landed_for_s = 0.0
        return self._landed_for_s >= _LANDED_FOR_S

    def _control(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        if not self.flying:
            return self._on_ground(nav, dt_s)
        self._disarm_timer_s = 0.0
        if self.mode == 9 or (self.mode == 6 and self._rtl_phase == "land"):
            return self._land(nav, dt_s)
        if self.mode == 6:
            self._rtl(nav)
        if self.mode in (0, 2):
            sp = self._make_setpoint(vn_mps=0.0, ve_mps=0.0, vd_mps=0.0, yaw_rad=self._yaw_ref)
            self._hold_here_keep_yaw(nav)
            self.nav_output = NavOutput(self._yaw_ref, self._yaw_ref)
            return tuple(self.controller.update(nav, sp, dt_s))
        t = self.target if self.mode == self.guided_mode else None
        if (
            t is not None
            and not t.has_position
            and (t.has_velocity or t.yaw_rate_radps is not None or t.vd_mps is not None)
        ):
            return self._velocity_control(nav, t, dt_s)
        self._vel_ref = None
        speed_h = self.wp_speed_mps
        self._move_reference(dt_s, speed_h, self.params.get("WP_SPEED_UP"), self.params.get("WP_SPEED_DN"))
        if self.taking_off and nav.altitude_m >= 0.95 * -self._goal[2]:
            self.taking_off = False
        r = self._ref
        dn, de = self._goal[0] - nav.north_m, self._goal[1] - nav.east_m
        bearing = math.atan2(de, dn)
        self.nav_output = NavOutput(self._yaw_ref, bearing, math.hypot(dn, de), nav.down_m - self._goal[2])
        sp = self._make_setpoint(north_m=r[0], east_m=r[1], down_m=r[2], yaw_rad=self._yaw_ref)
        return tuple(self.controller.update(nav, sp, dt_s))

    def _hold_here_keep_yaw(self, nav: NavState) -> None:
        self._ref = [nav.north_m, nav.east_m, nav.down_m]
        self._goal = (nav.north_m, nav.east_m, nav.down_m)
        self._ref_speed_h = nav.ground_speed_mps
        self._ref_speed_v = 0.0

    def _velocity_control(self, nav: NavState, t: GuidedTarget, dt_s: float) -> tuple[float, ...]:
        vn, ve = (t.vn_mps or 0.0), (t.ve_mps or 0.0)
        speed = math.hypot(vn, ve)
        vmax = self.params.get("SPEED_MAX")
        if speed > vmax:
            vn, ve = vn * vmax / speed, ve * vmax / speed
        # Velocity steps are slewed at WP_ACCEL (as ArduPilot's guided velocity shaping), so a
        # step in the command does not kick the attitude loops.
        if self._vel_ref is None:
            self._vel_ref = (nav.vn_mps, nav.ve_mps)
        dvn, dve = vn - self._vel_ref[0], ve - self._vel_ref[1]
        dv = math.hypot(dvn, dve)
        max_dv = self.params.get("WP_ACCEL") * dt_s
        if dv > max_dv:
            vn, ve = self._vel_ref[0] + dvn * max_dv / dv, self._vel_ref[1] + dve * max_dv / dv
        self._vel_ref = (vn, ve)
        if t.yaw_rate_radps is not None:
            self._yaw_ref = wrap_pi(self._yaw_ref + t.yaw_rate_radps * dt_s)
        elif t.yaw_rad is not None:
            self._yaw_ref = t.yaw_rad
        # The horizontal reference follows the vehicle so a later position target starts smoothly.
        self._ref[0], self._ref[1] = nav.north_m, nav.east_m
        self._goal = (nav.north_m, nav.east_m, self._goal[2])
        self._ref_speed_h = nav.ground_speed_mps
        self.nav_output = NavOutput(self._yaw_ref, math.atan2(ve, vn), 0.0, 0.0, speed - nav.ground_speed_mps)
        if t.vd_mps is not None:
            vd = max(-self.params.get("WP_SPEED_UP"), min(self.params.get("WP_SPEED_DN"), t.vd_mps))
            self._ref = [nav.north_m, nav.east_m, nav.down_m]
            self._goal = (nav.north_m, nav.east_m, nav.down_m)
            sp = self._make_setpoint(vn_mps=vn, ve_mps=ve, vd_mps=vd, yaw_rad=self._yaw_ref)
        else:
            self._move_reference(dt_s, 0.0, self.params.get("WP_SPEED_UP"), self.params.get("WP_SPEED_DN"))
            sp = self._make_setpoint(vn_mps=vn, ve_mps=ve, down_m=self._ref[2], yaw_rad=self._yaw_ref)
        return tuple(self.controller.update(nav, sp, dt_s))

    def _rtl(self, nav: NavState) -> None:
        """RTL phases: climb to RTL_ALT (or stay higher), fly home at that altitude, then land."""
        if self._rtl_phase == "climb":
            self._goal = (self._ref[0], self._ref[1], min(-self.params.get("RTL_ALT"), nav.down_m))
            self._rtl_phase = "climbing"
        elif self._rtl_phase == "climbing" and self._reference_reached():
            self._goal = (0.0, 0.0, self._goal[2])
            self._rtl_phase = "return"
        elif (
            self._rtl_phase == "return"
            and self._reference_reached()
            and math.hypot(nav.north_m, nav.east_m) < 1.0
        ):
            self._rtl_phase = "land"
            self.landing = True
            self._landed_for_s = 0.0

    def _land(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        self.landing = True
        if self._landed_check(nav, dt_s):
            self.flying = self.landing = False
            self._do_disarm("Land complete, disarming")
            return self._idle_outputs()
        # Hold the horizontal reference; descend at LAND_SPEED (slower for the last metres is
        # left to the controller's vertical-speed loop).
        self._move_reference(dt_s, self.wp_speed_mps, 0.0, 0.0)
        r = self._ref
        self.nav_output = NavOutput(
            self._yaw_ref, self._yaw_ref, math.hypot(r[0] - nav.north_m, r[1] - nav.east_m)
        )
        sp = self._make_setpoint(
            north_m=r[0], east_m=r[1], vd_mps=self.params.get("LAND_SPEED"), yaw_rad=self._yaw_ref
        )
        return tuple(self.controller.update(nav, sp, dt_s))

    def _on_ground(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        """Armed but not flying: idle rotors; RTL/LAND on the ground disarm; auto-disarm later."""
        if self.mode in (6, 9):
            self._do_disarm("Landed, disarming")
            return self._idle_outputs()
        delay = self.params.get("DISARM_DELAY")
        self._disarm_timer_s += dt_s
        if delay > 0 and self._disarm_timer_s >= delay:
            self._do_disarm("Disarming: no takeoff")
            return self._idle_outputs()
        self.controller.reset()
        w = self.params.get("MOT_SPIN_ARM") * self.max_rotor_radps
        return (w, w, w, w)

    def position_target(self) -> GuidedTarget | None:
        if not self.flying:
            return self.target
        if self.target is not None and not self.target.has_position and self.mode == self.guided_mode:
            return self.target
        g = self._goal
        return GuidedTarget(self.time_s, g[0], g[1], g[2], yaw_rad=self._yaw_ref)


_QUAD_ALIASES = {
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
}


def _quad_setpoint_factory() -> Callable[..., Any]:
    from autopilot.control.quad import QuadSetpoint

    def make(
        *,
        north_m: float | None = None,
        east_m: float | None = None,
        vn_mps: float | None = None,
        ve_mps: float | None = None,
        down_m: float | None = None,
        vd_mps: float | None = None,
        yaw_rad: float | None = None,
        yaw_rate_radps: float | None = None,
    ) -> Any:
        kw: dict[str, Any] = {}
        if north_m is not None:
            kw.update(horizontal="position", north_m=north_m, east_m=east_m)
        else:
            kw.update(horizontal="velocity", vn_mps=vn_mps or 0.0, ve_mps=ve_mps or 0.0)
        if down_m is not None:
            kw.update(vertical="altitude", down_m=down_m)
        else:
            kw.update(vertical="climb_rate", vd_mps=vd_mps or 0.0)
        if yaw_rate_radps is not None:
            kw.update(yaw_mode="rate", yaw_rate_radps=yaw_rate_radps)
        else:
            kw.update(yaw_mode="angle", yaw_rad=yaw_rad or 0.0)
        # Holding, the setpoint repeats step after step: reuse it (its validation is not free).
        if kw != last[0]:
            last[0], last[1] = kw, QuadSetpoint(**kw)
        return last[1]

    last: list[Any] = [None, None]
    return make


def make_firmware(kind: str, params: str | None = None, home: Home | None = None) -> Firmware:
    """The firmware for vehicle ``kind`` ("asv" or "quad") with controller parameter set ``params``
    (``autopilot/params/<name>.toml``; default medusa / quad-cole2018)."""
    from autopilot import PARAMS_DIR, paramfile
    from autopilot.geodetic import DEFAULT_HOME

    home = home or DEFAULT_HOME
    if kind == "asv":
        from autopilot.control.asv import AsvController, AsvGains

        gains = paramfile.load(AsvGains, PARAMS_DIR, params or "medusa")
        return AsvFirmware(home, gains, AsvController, top_speed_mps=gains.speed_max_mps)
    if kind == "quad":
        from autopilot.control.quad import QuadController, load_config

        config = load_config(params or "quad-cole2018")
        airframe = config.airframe
        hover = math.sqrt(airframe.weight_n / (4.0 * airframe.thrust_coeff))
        return QuadFirmware(
            home,
            config.gains,
            lambda g: QuadController(g, airframe),
            _quad_setpoint_factory(),
            max_rotor_radps=airframe.rotor_speed_max_radps,
            hover_rotor_radps=hover,
        )
    raise ValueError(f"vehicle kind {kind!r} unknown; use 'asv' or 'quad'")
