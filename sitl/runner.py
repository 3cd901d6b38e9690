"""One SITL vehicle process: simulated physics + autopilot firmware + MAVLink endpoint + clock.

Each physics step: the firmware reads the vehicle's NavState and returns actuator commands, the
vehicle advances ``physics_dt_s`` with them held, and the endpoint sends the telemetry streams
that fell due (paced clocks) or, in lockstep, those of the frame at its end (docs/lockstep.md).
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from autopilot.firmware import make_firmware
from autopilot.firmware.base import Firmware
from autopilot.geodetic import DEFAULT_HOME, Home
from autopilot.mavlink.endpoint import EndpointConfig, MavlinkEndpoint
from autopilot.nav import NavState
from autopilot.storage import VehicleStore, default_state_dir, state_file
from sitl.clock import DeadlineStats, LockstepClock, PacedClock, frame_steps
from sitl.environment import Current, Environment, Wind
from sitl.vehicles import SIM_PROFILES, SimVehicle, make_vehicle, sim_profile

TCP_BASE_PORT = 5760
GCS_BASE_PORT = 14550
API_BASE_PORT = 14540
PORTS_PER_INSTANCE = 10
_KEEPALIVE_S = 1.0  # lockstep: a heartbeat this often (wall time) while no frame runs
_BATCH_WALL_S = 0.02  # paced: poll the sockets at least this often (wall time)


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
    udp_out: tuple[tuple[str, int], ...] | None = None  # None = 14550 + 10 i and 14540 + 10 i
    tlog_path: str | None = None
    signing_key: bytes | None = field(default=None, repr=False)
    current_ne_mps: tuple[float, float] = (0.0, 0.0)
    wind_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # The vehicle's persistent state (autopilot.storage): a directory, "" = in memory only (nothing
    # survives the process), None = autopilot.storage.default_state_dir(); wipe = start afresh.
    state_dir: str | None = None
    wipe: bool = False

    def __post_init__(self) -> None:
        if self.vehicle not in SIM_PROFILES:
            names = " or ".join(repr(name) for name in SIM_PROFILES)
            raise ValueError(f"vehicle {self.vehicle!r} unknown; use {names}")
        if not 0 <= self.instance <= 250:
            raise ValueError(f"instance must be in 0..250, got {self.instance}")
        if self.sysid is not None and not 1 <= self.sysid <= 255:
            raise ValueError(f"sysid must be in 1..255, got {self.sysid}")
        if not (math.isfinite(self.physics_dt_s) and 0.0 < self.physics_dt_s <= 0.1):
            raise ValueError(f"physics step must be in (0, 100] ms, got {self.physics_dt_s * 1000:g} ms")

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
        return (("127.0.0.1", GCS_BASE_PORT + k), ("127.0.0.1", API_BASE_PORT + k))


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
            **profile.environment(environment),
        )
        self._idle_actuators = profile.idle_actuators()  # what a failed step falls back to
        self.firmware: Firmware = make_firmware(c.vehicle, c.params, c.home)
        self.firmware.store = VehicleStore(self.state_path, wipe=c.wipe)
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
        )
        self.steps = 0
        self.frames = 0
        self._nav: NavState = self.vehicle.nav()
        self.firmware.observe(self._nav)
        self._stop = False
        self._last_frame_wall = time.monotonic()
        self._step_errors = 0
        # Paced: a step is late when it starts more than one physics step (wall) after it fell due.
        self.deadlines = DeadlineStats(self.dt_s / self.clock.speedup if self.clock else self.dt_s)
        self._run_wall_s = 0.0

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

    def ready_line(self) -> str:
        c = self.config
        tcp = f"{c.tcp_host}:{self.endpoint.tcp_port}" if self.endpoint.tcp_port is not None else "none"
        outs = ",".join(f"{h}:{p}" for h, p in c.resolved_udp_out) or "none"
        clock = f"lockstep:{c.frame_s * 1000:g}ms" if c.lockstep else f"speedup:{c.speedup:g}"
        return (
            f"ready vehicle={c.vehicle} params={c.params or 'default'} sysid={c.resolved_sysid} "
            f"tcp={tcp} out={outs} clock={clock} signing={'on' if c.signing_key else 'off'} "
            f"tlog={c.tlog_path or '-'}"
        )

    def stop(self) -> None:
        self._stop = True

    def step(self) -> None:
        """One physics step with the firmware in the loop."""
        nav = self._nav
        try:
            actuators = self.firmware.update(nav, self.dt_s)
            self.vehicle.step(actuators)
        except Exception as exc:  # noqa: BLE001 - keep the vehicle alive; report the first few
            self._step_errors += 1
            if self._step_errors <= 5:
                print(f"sitl: step failed at t={self.sim_time_s:.2f} s: {exc!r}", file=sys.stderr)
            self.vehicle.step(self._idle_actuators)
        self.steps += 1
        self._nav = self.vehicle.nav()
        self.firmware.observe(self._nav)

    def frame(self) -> None:
        """Lockstep: one frame of physics, then the frame's telemetry ending in LOCAL_POSITION_NED."""
        assert self.lockstep is not None
        start = time.monotonic()
        for _ in range(self.lockstep.steps_per_frame):
            self.step()
        self.frames += 1
        self.endpoint.end_frame(self.sim_time_s)
        self._last_frame_wall = time.monotonic()
        self.deadlines.busy_s += self._last_frame_wall - start

    def run(self) -> None:
        """Serve until ``stop()`` (a signal handler calls it)."""
        wall0 = time.monotonic()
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
            **asdict(self.deadlines),
            "late_fraction": self.deadlines.late_fraction,
        }

    def write_stats(self, path: str) -> None:
        with open(path, "w", encoding="utf-8") as f:
            json.dump(self.stats(), f, indent=1)

    def _run_lockstep(self) -> None:
        while not self._stop:
            self.endpoint.poll(0.1)
            now = time.monotonic()
            if now - self._last_frame_wall >= _KEEPALIVE_S:
                # Sim time is paused: keep clients' link-alive timers happy (no sim-time content).
                self.endpoint.send_heartbeat()
                self._last_frame_wall = now

    def _run_paced(self) -> None:
        clock = self.clock
        assert clock is not None
        dt = self.dt_s
        batch = max(1, int(_BATCH_WALL_S * clock.speedup / dt))
        deadlines = self.deadlines
        monotonic = time.monotonic
        # Sim time 0 falls due when the loop starts, not when the process started.
        clock.rebase(self.sim_time_s, monotonic())
        while not self._stop:
            now = monotonic()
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
