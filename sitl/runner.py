"""One SITL vehicle process: simulated physics + autopilot firmware + MAVLink endpoint + clock.

Each physics step: the firmware reads the vehicle's NavState and returns actuator commands, the
vehicle advances ``physics_dt_s`` with them held, and the endpoint sends the telemetry streams
that fell due (paced clocks) or, in lockstep, those of the frame at its end (docs/lockstep.md).
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from autopilot.firmware import make_firmware
from autopilot.firmware.base import Firmware
from autopilot.geodetic import DEFAULT_HOME, Home
from autopilot.mavlink.endpoint import EndpointConfig, MavlinkEndpoint
from autopilot.mavlink.guards import report
from autopilot.nav import NavState
from autopilot.storage import StorageError, VehicleStore, default_state_dir, state_file
from sitl.clock import DeadlineStats, LockstepClock, PacedClock, frame_steps
from sitl.environment import Current, Environment, Wind
from sitl.environment.model import Disturbances, shared_origin_ne_m
from sitl.environment.params import ENVIRONMENT_SPECS, EnvironmentSettings
from sitl.faults import FAULT_SPECS, thrust_factors
from sitl.kernels import DEFAULT_KERNELS, check_sitl_kernels, resolve_kernels
from sitl.lifeline import Lifeline
from sitl.paramfiles import ParamLine, read_defaults, read_schedule
from sitl.sensors import SensorSuite
from sitl.vehicles import SIM_PROFILES, SimVehicle, make_vehicle, sim_profile

TCP_BASE_PORT = 5760
GCS_BASE_PORT = 14550  # sim_vehicle.py gives instance i's MAVProxy --out 14550+10i and 14551+10i
SECOND_BASE_PORT = 14551
PORTS_PER_INSTANCE = 10
_KEEPALIVE_S = 1.0  # lockstep: a heartbeat this often (wall time) while no frame runs
_BATCH_WALL_S = 0.02  # paced: poll the sockets at least this often (wall time)
# Paced: at most this many steps between two polls, whatever the speed-up, so a CPU that cannot keep
# the pace still hears its sockets and its lifeline every ~0.1 s (a step costs ~0.1 ms).
_MAX_BATCH_STEPS = 1000
_LIFELINE_CHECK_S = 0.25  # lockstep: a burst of setpoints checks the lifeline this often (wall)
PHYSICS_MS_RANGE = (0.1, 100.0)
MAX_ENV_SPEED_MPS = 100.0  # a current or wind beyond this is a typo, not a sea state


@dataclass(frozen=True)
class SitlConfig:
    vehicle: str
    params: str | None = None
    instance: int = 0
    home: Home = DEFAULT_HOME
    speedup: float = 1.0
    lockstep: bool = False
    frame_s: float = 0.1
    physics_dt_s: float = 0.01
    tcp_host: str = "127.0.0.1"
    tcp_port: int | None = None  # None = 5760 + 10 i; 0 = any free port; -1 = no TCP server
    sysid: int | None = None  # None = i + 1
    udp_out: tuple[tuple[str, int], ...] | None = None  # None = 14550 + 10 i and 14551 + 10 i
    tlog_path: str | None = None
    signing_key: bytes | None = field(default=None, repr=False)
    current_ne_mps: tuple[float, float] = (0.0, 0.0)
    wind_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # The vehicle's persistent state (autopilot.storage): a directory, "" = in memory only (nothing
    # survives the process), None = autopilot.storage.default_state_dir(); wipe = start afresh.
    state_dir: str | None = None
    wipe: bool = False
    # The read end of a pipe only the launcher holds the write end of: EOF = the launcher has gone.
    lifeline_fd: int | None = None
    idle_exit_s: float = 0.0  # stop after this long (wall) without a MAVLink message; 0 = never
    defaults_files: tuple[str, ...] = ()  # --defaults: .parm files applied at boot as defaults, in order
    param_schedule: str | None = None  # --param-schedule: "T_S NAME VALUE" lines set at sim time T_S
    kernels: str = DEFAULT_KERNELS  # --kernels: "python" (the reference), "compiled" or "auto" (sitl.kernels)

    def __post_init__(self) -> None:
        """Every start-up check: a ValueError whose text names the flag, the value and the fix."""
        if self.vehicle not in SIM_PROFILES:
            names = " or ".join(repr(name) for name in SIM_PROFILES)
            raise ValueError(f"--vehicle {self.vehicle!r} unknown; use {names}")
        if not 0 <= self.instance <= 250:
            raise ValueError(
                f"--instance {self.instance}: must be in 0..250 (ports 5760+10i, 14550+10i, 14551+10i and "
                "system id i+1 must stay valid)"
            )
        if self.sysid is not None and not 1 <= self.sysid <= 255:
            raise ValueError(f"--sysid {self.sysid}: must be in 1..255")
        lo, hi = PHYSICS_MS_RANGE
        if not (math.isfinite(self.physics_dt_s) and lo <= self.physics_dt_s * 1000 <= hi):
            raise ValueError(f"--physics-ms {self.physics_dt_s * 1000:g}: must be in [{lo:g}, {hi:g}] ms")
        if self.lockstep:
            frame_steps(self.frame_s, self.physics_dt_s)
        else:
            PacedClock(self.speedup)  # raises on a speed-up that is not in (0, MAX_SPEEDUP]
        if self.tcp_port is not None and not -1 <= self.tcp_port <= 65535:
            raise ValueError(f"--tcp-port {self.tcp_port}: must be in 0..65535 (0 = any free port)")
        for host, port in self.udp_out or ():
            if not 1 <= port <= 65535:
                raise ValueError(f"--out udp:{host}:{port}: the port must be in 1..65535")
        for flag, values in (("--current", self.current_ne_mps), ("--wind", self.wind_ned_mps)):
            if not all(math.isfinite(v) and abs(v) <= MAX_ENV_SPEED_MPS for v in values):
                text = ",".join(f"{v:g}" for v in values)
                raise ValueError(f"{flag} {text}: each component must be a finite speed within "
                                 f"+-{MAX_ENV_SPEED_MPS:g} m/s")
        if not (math.isfinite(self.idle_exit_s) and self.idle_exit_s >= 0.0):
            raise ValueError(f"--idle-exit-s {self.idle_exit_s!r}: must be a finite number of seconds >= 0 "
                             "(0 = never)")
        check_sitl_kernels(self.kernels)
        if self.lifeline_fd is not None and self.lifeline_fd < 0:
            raise ValueError(f"--lifeline-fd {self.lifeline_fd}: must be an open file descriptor (>= 0)")

    @property
    def resolved_sysid(self) -> int:
        return self.sysid if self.sysid is not None else self.instance + 1

    @property
    def resolved_tcp_port(self) -> int | None:
        if self.tcp_port is None:
            return TCP_BASE_PORT + PORTS_PER_INSTANCE * self.instance
        return None if self.tcp_port < 0 else self.tcp_port

    @property
    def resolved_udp_out(self) -> tuple[tuple[str, int], ...]:
        if self.udp_out is not None:
            return self.udp_out
        k = PORTS_PER_INSTANCE * self.instance
        return (("127.0.0.1", GCS_BASE_PORT + k), ("127.0.0.1", SECOND_BASE_PORT + k))


class SitlRunner:
    def __init__(self, config: SitlConfig) -> None:
        self.config = config
        c = config
        home_yaw = math.radians(c.home.heading_deg)
        profile = sim_profile(c.vehicle)
        environment = Environment(Current(*c.current_ne_mps), Wind(*c.wind_ned_mps))
        self.vehicle: SimVehicle = make_vehicle(
            c.vehicle,
            c.params,
            physics_dt_s=c.physics_dt_s,
            yaw_rad=home_yaw,
            **({"kernels": "compiled"} if resolve_kernels(c.kernels, c.vehicle) == "compiled" else {}),
            **profile.environment(environment),
        )
        self._idle_actuators = profile.idle_actuators()  # what a failed step falls back to
        self._actuator_count = profile.actuator_count
        self.disturbances = Disturbances(environment, self.vehicle.physics_dt_s,
                                         body_length_m=getattr(self.vehicle, "length_m", 0.0),
                                         origin_ne_m=shared_origin_ne_m(c.home))
        self.warnings: list[str] = []  # start-up warnings (unknown names in the parameter files)
        self._defaults = [line for path in c.defaults_files for line in read_defaults(path)]
        self._schedule = read_schedule(c.param_schedule) if c.param_schedule else []
        self._next_scheduled = 0
        self.firmware: Firmware = self._make_firmware()
        # The sensors (sampled only with AHRS_EKF_TYPE 3); their SIM_ parameters join the firmware's
        # table before the state file is read, so saved values come back, and before the parameter files
        # are applied, so a preset's sensor values reach them.
        self.sensors = SensorSuite(instance=c.instance, has_baro=profile.has_baro,
                                   home_lat_deg=c.home.lat_deg)
        SensorSuite.add_specs(self.firmware.params)
        self._install_sim_params(self.firmware, startup=True)
        self.firmware.store = VehicleStore(self.state_path, wipe=c.wipe)
        self.sensors.attach(self.firmware.params)
        self.firmware.set_sysid(c.resolved_sysid)  # the command line's, whatever the state file says
        _check_writable(self.state_path)
        self.lifeline = Lifeline(c.lifeline_fd) if c.lifeline_fd is not None else None
        self.dt_s = self.vehicle.physics_dt_s
        steps_per_frame = frame_steps(c.frame_s, self.dt_s)  # checked in every mode: a bad value is an error
        self.lockstep = LockstepClock(steps_per_frame) if c.lockstep else None
        self.clock = None if c.lockstep else PacedClock(c.speedup)
        self.endpoint = MavlinkEndpoint(
            self.firmware,
            EndpointConfig(
                sysid=c.resolved_sysid,
                tcp_host=c.tcp_host,
                tcp_port=c.resolved_tcp_port,
                udp_out=c.resolved_udp_out,
                signing_key=c.signing_key,
                tlog_path=c.tlog_path,
                lockstep=c.lockstep,
            ),
            on_setpoint=self.frame if c.lockstep else None,
            actuator_outputs=self.vehicle.actuator_outputs,
            on_reboot=self.reboot,
        )
        self.steps = 0
        self.frames = 0
        self._nav: NavState = self._navigate(self.vehicle.nav())
        self.firmware.observe(self._nav)
        self._stop = False
        self.stop_reason: str | None = None  # why run() returned: a signal, the lifeline, idle
        self._last_frame_wall = time.monotonic()
        self._lifeline_checked = self._last_frame_wall
        self._step_errors = 0
        # Paced: a step is late when it starts more than one physics step (wall) after it fell due.
        self.deadlines = DeadlineStats(self.dt_s / self.clock.speedup if self.clock else self.dt_s)
        self._run_wall_s = 0.0

    def _install_sim_params(self, fw: Firmware, *, startup: bool = False,
                            carry: dict[str, float] | None = None) -> None:
        """The simulator's SIM_* parameters in the firmware's table (as ArduPilot SITL has them, so a
        ground station can set them live), then the --defaults files, then (after a reboot) the
        simulator's own values carried over: the simulated world does not reboot with the firmware.
        Other parameter specs (the sensors') must be in the table before this runs, so that --defaults
        reaches them."""
        for spec in (*ENVIRONMENT_SPECS, *FAULT_SPECS):
            fw.params.add(spec)
        for line in self._defaults:
            result = fw.params.set_default(line.name, line.value)
            if startup and not result.accepted:
                # ArduPilot ignores a defaults-file name it does not know and says so; so do we.
                self.warnings.append(f"{line.where}: {result.reason}; ignored")
            elif startup and result.reason:
                self.warnings.append(f"{line.where}: {result.reason}")
        if startup:
            for line in self._schedule:
                if line.name not in fw.params:
                    self.warnings.append(f"{line.where}: unknown parameter {line.name!r}; ignored")
        for name, value in (carry or {}).items():
            if name in fw.params:
                fw.params.set(name, value)
        fw.params.watch("SIM_", self._sim_param_changed)
        self._sim_param_changed()

    def _sim_param_changed(self, name: str = "", value: float = 0.0) -> None:
        get = self.firmware.params.get if hasattr(self, "firmware") else None
        if get is None:
            return
        self.disturbances.configure(EnvironmentSettings.from_params(get))
        factors = thrust_factors(int(get("SIM_ENGINE_FAIL")), get("SIM_ENGINE_MUL"), self._actuator_count)
        set_factors = getattr(self.vehicle, "set_thrust_factors", None)
        if set_factors is not None:
            set_factors(factors)

    def _run_schedule(self) -> None:
        """Apply the scheduled parameter changes due at the start of this step."""
        t = self.sim_time_s + 1e-9  # steps are counted, so a due time is met on the same step every run
        while self._next_scheduled < len(self._schedule) and self._schedule[self._next_scheduled].time_s <= t:
            line: ParamLine = self._schedule[self._next_scheduled]
            self._next_scheduled += 1
            if line.name in self.firmware.params:
                self.firmware.params.set(line.name, line.value)

    @property
    def state_path(self) -> Path | None:
        """The vehicle's state file (one per system id), or None when kept in memory."""
        c = self.config
        if c.state_dir == "":
            return None
        base = Path(c.state_dir) if c.state_dir is not None else default_state_dir()
        return state_file(base, c.resolved_sysid)

    @property
    def sim_time_s(self) -> float:
        return self.steps * self.dt_s

    def open(self) -> None:
        self.endpoint.open()
        if self.lifeline is not None:
            self.endpoint.watch(self.lifeline.fileno(), self._check_lifeline)

    def ready_line(self) -> str:
        c = self.config
        tcp = f"{c.tcp_host}:{self.endpoint.tcp_port}" if self.endpoint.tcp_port is not None else "none"
        outs = ",".join(f"{h}:{p}" for h, p in c.resolved_udp_out) or "none"
        clock = f"lockstep:{c.frame_s * 1000:g}ms" if c.lockstep else f"speedup:{c.speedup:g}"
        return (
            f"ready vehicle={c.vehicle} params={c.params or 'default'} sysid={c.resolved_sysid} "
            f"pid={os.getpid()} tcp={tcp} out={outs} clock={clock} "
            f"signing={'on' if self.endpoint.signing.enabled else 'off'} tlog={c.tlog_path or '-'}"
        )

    def _make_firmware(self) -> Firmware:
        """The firmware, its inner loops compiled with ``--kernels compiled`` (the same numbers)."""
        c = self.config
        fw = make_firmware(c.vehicle, c.params, c.home)
        if resolve_kernels(c.kernels, c.vehicle) == "compiled":
            from autopilot.control import compiled_controller

            fw.controller = compiled_controller(fw.controller)  # type: ignore[attr-defined]
        return fw

    def reboot(self) -> None:
        """PREFLIGHT_REBOOT_SHUTDOWN: a new firmware in place of the old one, reading the same state
        file (parameters, missions, signing), booting now (its EKF comes up 2 s later); the physics,
        the clock and the sockets carry on (docs/sitl.md, "Reboot")."""
        store = self.firmware.store
        fw = self._make_firmware()
        old = self.firmware.params
        self.firmware = fw  # the SIM_* watcher reads the table being built
        SensorSuite.add_specs(fw.params)
        # Every simulator parameter (SIM_*, whoever declares it) keeps its value across the reboot.
        carry = {name: old.wire(name) for name in old.names() if name.startswith("SIM_")}
        self._install_sim_params(fw, carry=carry)
        fw.store = store
        self.sensors.attach(fw.params)
        # A SYSID_THISMAV set (and saved) before the reboot takes effect now; else the one in use stays.
        sysid = int(store.get("params", {}).get("SYSID_THISMAV", self.endpoint.sysid))
        fw.set_sysid(sysid)
        fw.boot_s = self.sim_time_s
        fw.observe(self._nav)
        self.endpoint.replace_firmware(fw, sysid)

    def stop(self, reason: str = "stop requested") -> None:
        if not self._stop:
            self.stop_reason = reason
        self._stop = True

    def _check_lifeline(self) -> None:
        if self.lifeline is not None and self.lifeline.check():
            self.stop("lifeline closed: the launcher has gone")

    def _check_idle(self, now: float) -> None:
        idle = self.config.idle_exit_s
        if idle > 0 and now - self.endpoint.last_rx_wall_s >= idle:
            self.stop(f"idle: no MAVLink message for {idle:g} s (--idle-exit-s {idle:g})")

    def step(self) -> None:
        """One physics step with the firmware in the loop."""
        nav = self._nav
        if self._schedule:
            self._run_schedule()
        if self.disturbances.active:
            feel = getattr(self.vehicle, "feel", None)  # a class without it feels the constant environment
            if feel is not None:
                # The disturbance at the TRUE position and height (nav may be an estimate).
                feel(self.disturbances.sample(self.sim_time_s, self.vehicle.nav()))
        try:
            actuators = self.firmware.update(nav, self.dt_s)
            self.vehicle.step(actuators)
        except Exception as exc:  # noqa: BLE001 - keep the vehicle alive; report the first few
            self._step_errors += 1
            if self._step_errors <= 5:
                report(f"sitl: step failed at t={self.sim_time_s:.2f} s: {exc!r}")
            self.vehicle.step(self._idle_actuators)
        self.steps += 1
        self._nav = self._navigate(self.vehicle.nav())
        self.firmware.observe(self._nav)

    def _navigate(self, truth: NavState) -> NavState:
        """What the firmware navigates on: the truth (AHRS_EKF_TYPE 10, no sensor drawn) or its EKF on
        the sensors sampled from the truth (3). The truth stays the firmware's ``sim_truth``."""
        fw = self.firmware
        fw.sim_truth = truth
        if not fw.uses_ekf:
            return truth
        return fw.estimate(self.sensors.sample(truth, self.dt_s), self.dt_s)

    def frame(self) -> None:
        """Lockstep: one frame of physics, then the frame's telemetry ending in LOCAL_POSITION_NED."""
        assert self.lockstep is not None
        if self._stop:
            return  # stopping: the rest of a burst of setpoints runs no physics
        start = time.monotonic()
        for _ in range(self.lockstep.steps_per_frame):
            self.step()
        self.frames += 1
        self.endpoint.end_frame(self.sim_time_s)
        end = self._last_frame_wall = time.monotonic()
        self.deadlines.busy_s += end - start
        if self.lifeline is not None and end - self._lifeline_checked >= _LIFELINE_CHECK_S:
            # A burst of setpoints in one socket read can run frames for longer than the lifeline's
            # bound before poll() looks at the pipe again.
            self._lifeline_checked = end
            self._check_lifeline()

    def run(self) -> None:
        """Serve until ``stop()`` (a signal handler, the lifeline or the idle timer calls it)."""
        wall0 = time.monotonic()
        self.endpoint.last_rx_wall_s = wall0  # idle counts from here, not from the process start
        self._check_lifeline()  # the launcher may have gone while we started
        self.endpoint.tick(0.0)
        self.endpoint.poll(0.0)
        try:
            if self.lockstep is not None:
                self._run_lockstep()
            else:
                self._run_paced()
        finally:
            self.endpoint.close()
            self._run_wall_s = time.monotonic() - wall0

    def stats(self) -> dict:
        """Timing statistics of the run so far (docs/performance.md defines a late step)."""
        c = self.config
        return {
            "vehicle": c.vehicle,
            "sysid": c.resolved_sysid,
            "clock": "lockstep" if c.lockstep else "paced",
            "speedup": None if c.lockstep else c.speedup,
            "physics_dt_s": self.dt_s,
            "steps": self.steps,
            "frames": self.frames,
            "sim_time_s": self.sim_time_s,
            "run_wall_s": self._run_wall_s,
            "cpu_s": time.process_time(),  # this process's user + system CPU so far
            "step_errors": self._step_errors,
            "stop_reason": self.stop_reason,
            **asdict(self.deadlines),
            "late_fraction": self.deadlines.late_fraction,
            **self.endpoint.stats(),
        }

    def write_stats(self, path: str) -> None:
        """The statistics as strict JSON (no NaN/Infinity tokens: a non-finite number is null)."""
        body = json.dumps(_strict(self.stats()), indent=1, allow_nan=False)
        with open(path, "w", encoding="utf-8") as f:
            f.write(body)

    def _run_lockstep(self) -> None:
        while not self._stop:
            self.endpoint.poll(0.1)
            now = time.monotonic()
            self._check_idle(now)
            if now - self._last_frame_wall >= _KEEPALIVE_S:
                # Sim time is paused: keep clients' link-alive timers happy (no sim-time content).
                self.endpoint.send_heartbeat()
                self._last_frame_wall = now

    def _run_paced(self) -> None:
        clock = self.clock
        assert clock is not None
        dt = self.dt_s
        batch = max(1, min(_MAX_BATCH_STEPS, int(_BATCH_WALL_S * clock.speedup / dt)))
        deadlines = self.deadlines
        monotonic = time.monotonic
        # Sim time 0 falls due when the loop starts, not when the process started.
        clock.rebase(self.sim_time_s, monotonic())
        while not self._stop:
            now = monotonic()
            self._check_idle(now)
            due = clock.sim_due_s(now)
            n = 0
            while (self.steps + 1) * dt <= due + 1e-12 and n < batch:
                start = monotonic()
                deadlines.record(start - clock.wall_at((self.steps + 1) * dt), self.sim_time_s)
                self.step()
                self.endpoint.tick(self.sim_time_s)
                deadlines.busy_s += monotonic() - start
                n += 1
            if n == batch and clock.sim_due_s(monotonic()) - self.sim_time_s > 0.25 * clock.speedup:
                # The CPU cannot keep this pace: run as fast as it can without a catch-up burst.
                clock.rebase(self.sim_time_s, monotonic())
                deadlines.rebased(self.sim_time_s)
            wait = clock.wall_at((self.steps + 1) * dt) - time.monotonic()
            self.endpoint.poll(min(max(wait, 0.0), 0.05))


def _strict(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None (JSON null)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _strict(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_strict(v) for v in value]
    return value


def _check_writable(path: Path | None) -> None:
    """The state file's directory must be one we can write, or the first save (seconds or hours
    later) would fail; say so at start-up instead."""
    if path is None:
        return
    directory = path.parent
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StorageError(
            f"--state-dir {directory}: cannot create it ({exc.strerror}); give a writable directory, "
            "or '' to keep the state in memory"
        ) from None
    if not os.access(directory, os.W_OK | os.X_OK):
        raise StorageError(
            f"--state-dir {directory}: not writable; give a writable directory, or '' to keep the state "
            "in memory"
        )
