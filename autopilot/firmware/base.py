"""What every vehicle class's firmware shares: arming and pre-arm checks, the mode switch, guided
setpoints and their timeout, telemetry state, the battery model and the update loop. Pure logic,
no I/O.

The MAVLink endpoint calls the command and setpoint methods with decoded fields and reads the
telemetry properties; the SITL runner calls ``update(nav, dt_s)`` every physics step and applies
the actuator commands it returns. Every time is simulation time (``NavState.time_s``), so a run
is repeatable. Semantics follow ArduPilot Rover (boat) and Copter where they are documented
(docs/reference/ardupilot.md §1.2 and §2). A family (``rover``, ``copter``) subclasses ``Firmware``
with its mode table (``Mode`` objects numbered by an ``IntEnum``), parameters and control laws.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from enum import IntEnum
from typing import TYPE_CHECKING

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.battery import Battery
from autopilot.estimation import EkfType
from autopilot.estimation.ekf import ErrorStateEkf
from autopilot.estimation.params import EkfNoise, ekf_specs
from autopilot.estimation.samples import SensorFrame
from autopilot.fence import Fence
from autopilot.firmware.commands import ACCEPTED, COMMON, FAILED, UNSUPPORTED, CommandHandler
from autopilot.firmware.failsafe import Failsafes
from autopilot.firmware.missions import MissionSupport
from autopilot.firmware.mode import Mode
from autopilot.firmware.navigation import HomeAndGoto
from autopilot.firmware.param_specs import FamilyDefaults, common_specs
from autopilot.firmware.setpoints import (
    GLOBAL_ABSOLUTE_FRAMES,
    GLOBAL_RELATIVE_FRAMES,
    LOCAL_FRAMES,
    GuidedTarget,
    Refusal,
    decode,
    global_to_ned,
)
from autopilot.firmware.status import VehicleStatus
from autopilot.geodetic import Home
from autopilot.nav import NavState
from autopilot.parameters import PROJECT_PREFIX, ParameterTable, ParamSpec
from autopilot.rc import ManualAxes, RcInput
from autopilot.storage import StorageError, VehicleStore

if TYPE_CHECKING:
    from autopilot.firmware.profiles import OutputScaling

# A real vehicle needs GPS lock and EKF convergence before it may arm; SITL's take about this long.
EKF_READY_AFTER_S = 2.0
STATUSTEXT_REPEAT_S = 2.0  # the same refusal is reported at most this often (sim time)

_ALL_GLOBAL_FRAMES = GLOBAL_RELATIVE_FRAMES | GLOBAL_ABSOLUTE_FRAMES
SPEED_MAX = f"{PROJECT_PREFIX}SPEED_MAX"


@dataclass(frozen=True, slots=True)
class NavOutput:
    """What NAV_CONTROLLER_OUTPUT reports: the guidance the firmware is following."""

    nav_bearing_rad: float = 0.0
    target_bearing_rad: float = 0.0
    wp_dist_m: float = 0.0
    alt_error_m: float = 0.0
    speed_error_mps: float = 0.0


class Firmware(HomeAndGoto, VehicleStatus):
    """What every vehicle class shares. A family sets the class attributes below, its parameters
    and its control laws; its modes do the rest."""

    mav_type = mavlink.MAV_TYPE_GENERIC
    # Mode number (the family's IntEnum member) -> the class of that mode.
    mode_classes: Mapping[IntEnum, type[Mode]] = {}
    boot_mode: IntEnum  # the mode at power-on
    guided_mode: IntEnum  # the mode external control flies in (GUIDED)
    rtl_mode: IntEnum  # what MAV_CMD_NAV_RETURN_TO_LAUNCH switches to
    auto_mode: IntEnum  # the mode that flies the stored mission (AUTO)
    loiter_mode: IntEnum  # what MAV_CMD_NAV_LOITER_UNLIM switches to
    commands: Mapping[int, CommandHandler] = COMMON
    arm_text: str  # the STATUSTEXT on arming, as the ArduPilot vehicle says it
    disarm_text: str
    base_mode_flags = 0  # HEARTBEAT base_mode bits this vehicle always reports
    output_scaling: OutputScaling  # actuator commands -> SERVO_OUTPUT_RAW and VFR_HUD throttle
    extra_capabilities = 0  # AUTOPILOT_VERSION capability bits of this family (SET_ATTITUDE_TARGET)
    # What ArduPilot's Rover and Copter name or default differently (parameters, RC mode switch).
    family = FamilyDefaults("MODE_CH", 8, "MODE", 0, {}, 910, 0.0, 5, 0, 6)
    manual_axes = ManualAxes(None, None, None, None)  # MANUAL_CONTROL axes -> channels (none)
    failsafe_class: type[Failsafes] = Failsafes
    fence_alt_max = False  # the maximum-altitude fence applies (Copter)
    wp_speed_param = "WP_SPEED"  # the speed of position targets and RTL
    banner_text = "coopsim SITL"  # what it says it is (send_banner)
    fs_ekf_action = (1, 3)  # FS_EKF_ACTION default and maximum (Copter: 1 land .. 3; Rover: 1 Hold .. 2)

    def __init__(self, home: Home, extra_specs: list[ParamSpec]) -> None:
        self.home = home  # the EKF origin: {G}'s origin, what LOCAL_POSITION_NED is relative to
        # Home (HOME_POSITION, RTL, altitudes "relative to home"): the origin until DO_SET_HOME moves it,
        # as ArduPilot keeps home apart from the EKF origin.
        self.home_point = home
        self.home_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
        specs = common_specs(1, self.family) + extra_specs + ekf_specs(*self.fs_ekf_action)
        self.params = ParameterTable(specs)
        # AHRS_EKF_TYPE 3: the filter on the sensors the SITL hands over (``estimate``); built on first use.
        self.ekf: ErrorStateEkf | None = None
        # The simulator's truth, kept apart from ``nav`` (the estimate): only SIM_STATE/SIMSTATE report it,
        # as ArduPilot SITL's simulator does; None on a vehicle without a simulator.
        self.sim_truth: NavState | None = None
        self.boot_s = 0.0  # sim time the firmware started (PREFLIGHT_REBOOT_SHUTDOWN restarts it later)
        self.armed = False
        self.modes: dict[int, Mode] = {number: cls(self, number) for number, cls in self.mode_classes.items()}
        self.flight_mode: Mode = self.modes[self.boot_mode]
        self.time_s = 0.0
        self.nav: NavState | None = None
        self.target: GuidedTarget | None = None
        self.nav_output = NavOutput()
        self.speed_override_mps: float | None = None  # DO_CHANGE_SPEED
        self.outbox: list[tuple[int, str]] = []  # (MAV_SEVERITY, text) for STATUSTEXT
        self.events: list[str] = []  # "home" when home is set (the endpoint sends HOME_POSITION)
        self._last_text_s: dict[str, float] = {}
        self._ekf_was_ready = False
        self.battery = Battery(self.params)
        self.actuators: tuple[float, ...] = ()
        self.rc = RcInput(self.params, self.family.mode_channel_param, self.family.mode_param_prefix,
                          self._mode_switch)
        self.fence = Fence(self.params, has_alt_max=self.fence_alt_max)
        self.failsafes = self.failsafe_class(self)
        # What survives a restart (signing timestamp, missions, saved parameters): the SITL runner gives
        # the vehicle's state file; a firmware built alone keeps it in memory.
        self._store = VehicleStore(None)
        self._saving_params = True
        self._param_save_reported = False
        self.missions = MissionSupport(self, self._store)
        self.params.watch("", self._param_changed)
        self.params.watch("EK3_", self._ekf_noise_changed)
        self.params.watch("AHRS_EKF_TYPE", self._ekf_type_changed)

    @property
    def store(self) -> VehicleStore:
        return self._store

    @store.setter
    def store(self, store: VehicleStore) -> None:
        self._store = store
        self.missions.attach(store)  # the mission, fence and rally lists live in the state file
        self._load_params()

    # ---------------------------------------------------------------- saved parameters
    def _load_params(self) -> None:
        """The parameters saved in the state file (values that differ from the defaults, as
        ArduPilot's eeprom keeps them). A value this table refuses is left at its default."""
        saved = self._store.get("params", {})
        if not isinstance(saved, dict) or not all(isinstance(v, int | float) for v in saved.values()):
            raise StorageError(f"{self._store.path}: the params section is not a table of numbers; start "
                               "with --wipe to replace it")
        self._saving_params = False
        try:
            for name, value in saved.items():
                if name in self.params:
                    self.params.set(name, float(value))
        finally:
            self._saving_params = True

    def _param_changed(self, name: str, value: float) -> None:
        if not self._saving_params:
            return
        try:
            self._store.put("params", self.params.changed())
        except StorageError as exc:
            # The value is in force; only saving it failed (a full disk): say so once, fly on.
            if not self._param_save_reported:
                self._param_save_reported = True
                self.say(f"Param save failed: {exc}"[:50], mavlink.MAV_SEVERITY_WARNING)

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
    def mode(self) -> IntEnum:
        """The current mode's number (HEARTBEAT custom_mode)."""
        return self.flight_mode.number

    @property
    def mode_name(self) -> str:
        return self.flight_mode.name

    @property
    def uses_ekf(self) -> bool:
        """AHRS_EKF_TYPE 3: the navigation state is the EKF's on the sensors, not the simulator's truth."""
        return self.params.get("AHRS_EKF_TYPE") == EkfType.EKF3

    @property
    def ekf_ready(self) -> bool:
        if self.time_s - self.boot_s < EKF_READY_AFTER_S or not self._nav_finite():
            return False
        return not self.uses_ekf or (self.ekf is not None and self.ekf.position_ok)

    def estimate(self, frame: SensorFrame, dt_s: float) -> NavState:
        """One EKF step on this physics step's sensor readings (AHRS_EKF_TYPE 3); its STATUSTEXTs said."""
        ekf = self.ekf
        if ekf is None:
            from autopilot.mavlink.sensor_messages import EARTH_FIELD_MGAUSS  # the WMM field the EKF expects

            ekf = self.ekf = ErrorStateEkf(EkfNoise.from_table(self.params), EARTH_FIELD_MGAUSS)
        try:
            nav = ekf.step(frame, dt_s)
        except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
            # A filter that broke must not stop the vehicle: start a new one, fly on the last state.
            self.ekf = None
            self.say(f"EKF3 IMU0 restarted: {type(exc).__name__}", mavlink.MAV_SEVERITY_CRITICAL, key="ekf")
            if self.nav is not None:
                return self.nav
            raise
        if ekf.events:
            for text in ekf.events:
                glitch = "Glitch" in text
                self.say(text, mavlink.MAV_SEVERITY_WARNING if glitch else mavlink.MAV_SEVERITY_INFO)
            ekf.events.clear()
        return nav

    def _ekf_type_changed(self, name: str, value: float) -> None:
        """A change of AHRS_EKF_TYPE starts a fresh filter when it next runs (ArduPilot needs a reboot;
        here it is live, and an old filter's state would be stale)."""
        self.ekf = None

    def _ekf_noise_changed(self, name: str, value: float) -> None:
        if self.ekf is not None:
            self.ekf.noise = EkfNoise.from_table(self.params)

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
        if not self.flight_mode.allows_arming:
            reasons.append("Mode not armable")
        return reasons

    def base_mode(self) -> int:
        flags = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | self.base_mode_flags
        if self.armed:
            flags |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        mode = self.flight_mode
        if mode.is_autopilot:
            flags |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
        if mode.has_manual_input:
            flags |= mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        return flags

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
        self.say(self.arm_text)
        return ACCEPTED

    def disarm(self, force: bool = False) -> int:
        if not self.armed:
            return ACCEPTED
        if not force and not self._may_disarm():
            self.say("Disarm refused: vehicle is flying", mavlink.MAV_SEVERITY_CRITICAL)
            return FAILED
        self.do_disarm(self.disarm_text)
        return ACCEPTED

    def do_disarm(self, text: str) -> None:
        """Disarm without checks, saying ``text`` (landing, auto-disarm, a forced disarm)."""
        self.armed = False
        self._on_disarm()
        self.say(text)

    def _may_disarm(self) -> bool:
        return True

    def _on_arm(self) -> None:
        pass

    def _on_disarm(self) -> None:
        pass

    def set_mode(self, number: int) -> int:
        """Switch to mode ``number`` (MAV_RESULT); re-selecting the current mode re-runs its checks."""
        mode = self.modes.get(number)
        if mode is None:
            self.say(f"Unknown mode {number}", mavlink.MAV_SEVERITY_WARNING)
            return FAILED
        reason = mode.refusal()
        if reason:
            self.say(f"Mode change to {mode.name} failed: {reason}", mavlink.MAV_SEVERITY_WARNING)
            return FAILED
        if mode is not self.flight_mode:
            self.flight_mode.exit()
            self.flight_mode = mode
            self.target = None
            self._mode_changed()
            mode.enter()
        return ACCEPTED

    def _mode_changed(self) -> None:
        """What every mode change resets in this family, before the new mode's ``enter``."""

    def auto_runner(self) -> Mode:
        """The AUTO mode object: it runs the mission's commands (autopilot.mission.executor)."""
        return self.modes[self.auto_mode]

    # ---------------------------------------------------------------- commands
    def command(self, cmd: int, p: tuple[float, ...], frame: int | None = None) -> int:
        """Handle COMMAND_LONG (``frame`` None) or COMMAND_INT; returns the MAV_RESULT."""
        handler = self.commands.get(cmd)
        if handler is None:
            return UNSUPPORTED
        return handler(self, p, frame)

    @property
    def wp_speed_mps(self) -> float:
        """Speed for position targets and RTL: WP_SPEED unless DO_CHANGE_SPEED set one."""
        if self.speed_override_mps is not None:
            return min(self.speed_override_mps, self.params.get(SPEED_MAX))
        return self.params.get(self.wp_speed_param)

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
        shape = LOCAL_FRAMES.get(frame)
        if shape is None:
            self.say(f"Guided: frame {frame} not supported", mavlink.MAV_SEVERITY_WARNING, key="frame")
            return False
        offset, body = shape
        return self._setpoint(type_mask, pos, vel, yaw, yaw_rate, offset=offset, body=body)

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
        if frame not in _ALL_GLOBAL_FRAMES:
            self.say(f"Guided: frame {frame} not supported", mavlink.MAV_SEVERITY_WARNING, key="frame")
            return False
        pos = global_to_ned(frame, type_mask, lat_int, lon_int, alt_m, self.home)
        if isinstance(pos, Refusal):
            self.say(pos.text, mavlink.MAV_SEVERITY_WARNING, key=pos.key)
            return False
        return self._setpoint(type_mask, pos, vel, yaw, yaw_rate, offset=False, body=False)

    def _setpoint(
        self,
        mask: int,
        pos: tuple[float, float, float],
        vel: tuple[float, float, float],
        yaw: float,
        yaw_rate: float,
        *,
        offset: bool,
        body: bool,
    ) -> bool:
        mode = self.flight_mode
        if not mode.in_guided_mode:
            text = f"Setpoint ignored: not in GUIDED ({mode.name})"
            self.say(text, mavlink.MAV_SEVERITY_WARNING, key="mode")
            return False
        target = decode(
            mask, pos, vel, yaw, yaw_rate, offset=offset, body=body, nav=self.nav, now_s=self.time_s
        )
        if target is None:
            return False
        if isinstance(target, Refusal):
            self.say(target.text, mavlink.MAV_SEVERITY_WARNING, key=target.key)
            return False
        reason = mode.target_refusal(target)
        if reason:
            self.say(f"Setpoint ignored: {reason}", mavlink.MAV_SEVERITY_WARNING, key="refused")
            return False
        self.target = target
        mode.set_target(target)
        return True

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
            out = self.idle_outputs()
        else:
            target = self.target
            if (
                target is not None
                and target.times_out
                and self.flight_mode.in_guided_mode
                and self.time_s - target.received_s > self.params.get("GUID_TIMEOUT")
            ):
                self.flight_mode.guided_timeout()
            out = self._control(nav, dt_s) if self.armed else self.idle_outputs()
        self.actuators = out
        battery = self.battery  # Battery.draw, inlined: this runs every physics step
        battery.current_a = current = self._current_a(out)
        battery.consumed_mah += current * dt_s / 3.6
        if self.time_s >= self.failsafes.next_s:
            self.failsafes.run(self.time_s)  # RC loop, GCS, battery, fence: each at its own rate
        return out

    def _control(self, nav: NavState, dt_s: float) -> tuple[float, ...]:
        """Armed, with a finite state: the current mode flies."""
        return self.flight_mode.update(nav, dt_s)

    def idle_outputs(self) -> tuple[float, ...]:
        """The actuator commands of a vehicle at rest (disarmed, or no finite state)."""
        raise NotImplementedError

    def _current_a(self, out: tuple[float, ...]) -> float:
        return 0.0

    def position_target(self) -> GuidedTarget | None:
        """The target POSITION_TARGET_LOCAL_NED reports (None = nothing commanded)."""
        return self.flight_mode.position_target()
