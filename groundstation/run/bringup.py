"""Bring-up: from a mission's vehicles to vehicles ready to follow their paths.

1. connect: launch a SITL for every ``connection = "launch"`` vehicle (unless attaching), open the
   MAVLink links, wait for a heartbeat, and ask for the ground station's streams only;
2. GUIDED and armed, retried once a second of sim time while the vehicles' position estimate and
   pre-arm checks are not ready (as ArduPilot's are not at boot);
3. take-off of the flying classes to their altitude, the surface vehicles held where they are
   meanwhile (groundstation.profiles).

Frames run all along (in lockstep nothing moves otherwise), from the same :class:`FrameClock` as the
mission loop.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from groundstation.mission import Mission
from groundstation.outputs.contract import SITL_PARM
from groundstation.profiles import nouns
from groundstation.run.frames import FrameClock, RunVehicle
from groundstation.run.options import RunError, RunOptions
from groundstation.vehicles.fleet import Fleet, SitlSpec, home_of
from groundstation.vehicles.link import LinkError, VehicleLink, ground_station_streams
from groundstation.vehicles.truth import wants_truth

ARM_WITHIN_S = 60.0  # sim time
# Launched vehicles per SITL process (docs/performance.md, "Vehicles per SITL process": measured).
DEFAULT_VEHICLES_PER_SITL = 1
TAKEOFF_WITHIN_S = 120.0  # sim time
# Runs at least this long (sim time) launch their SITLs with every compiled kernel (--kernels compiled);
# shorter ones leave the SITL's `auto` (the quad's). Compiling the ASV too costs a SITL ~0.3 s more CPU at
# start-up (numba's import and cache load) and saves ~63 % of its physics step (firmware + thrusters +
# hull: 23.7 -> ~8.7 us on an idle machine): it pays after ~20 000 steps, 200 s at 100 Hz
# (docs/performance.md, section 5); 300 s leaves a margin.
COMPILED_KERNELS_AFTER_S = 300.0


class BringUp:
    """``event(vehicle, kind, text)`` reports what happens (the run's event log)."""

    def __init__(
        self,
        mission: Mission,
        options: RunOptions,
        vehicles: dict[str, RunVehicle],
        fleet: Fleet,
        clock: FrameClock,
        event: Callable[[str | None, str, str], None],
        params_dir: Path | None = None,
    ) -> None:
        self.mission = mission
        self.params_dir = params_dir  # where each launched SITL's .parm file goes (the run's directory)
        self.opt = options
        self.vehicles = vehicles
        self.fleet = fleet
        self.clock = clock
        self.event = event

    def run(self) -> None:
        self.clock.start()
        self.connect()
        self.arm()
        self.take_off()

    # ----------------------------------------------------------------- connect
    def _sitl_clock_args(self) -> list[str]:
        """The options every launched SITL process shares: its clock, and its kernels for a long run."""
        kernels = []
        if (self.opt.duration_s or self.mission.duration_s) >= COMPILED_KERNELS_AFTER_S:
            kernels = ["--kernels", "compiled"]
        if self.opt.clock == "lockstep":
            return ["--lockstep", "--frame-ms", str(self.clock.frame_ms), *kernels]
        if self.opt.clock == "speedup":
            return ["--speedup", f"{self.opt.speedup:g}", *kernels]
        return kernels

    def _launched(self, v: RunVehicle) -> bool:
        return v.id not in self.opt.connect and not self.opt.attach and v.spec.connection == "launch"

    def _sitl_spec(self, v: RunVehicle) -> SitlSpec:
        h = self.mission.home
        lat, lon = home_of(h.lat_deg, h.lon_deg, v.spec.start.north_m, v.spec.start.east_m)
        # Without a port base the SITL binds any free port and names it in its ready line: no window
        # between choosing a port here and binding it there for another run to take it in.
        port = 0 if self.opt.port_base is None else self.opt.port_base + 10 * v.spec.instance
        return SitlSpec(
            v.id,
            v.spec.vehicle_class,
            v.spec.params,
            v.spec.instance,
            (lat, lon, h.alt_m, v.spec.start.yaw_deg),
            port,
            self._sitl_clock_args(),
            # The vehicle's own environment (mission [vehicles.environment]): --current / --wind,
            # and the [environment] preset's parameters as --defaults.
            extra_args=v.spec.environment.sitl_args() + self._defaults_args(v),
        )

    def launch(self) -> dict[str, str]:
        """Start the SITLs of the launched vehicles, ``vehicles_per_sitl`` to a process in mission
        order (the CLI flag, else the mission's key, else DEFAULT_VEHICLES_PER_SITL); their connections."""
        launched = [v for v in self.vehicles.values() if self._launched(v)]
        per = self.opt.vehicles_per_sitl or self.mission.vehicles_per_sitl or DEFAULT_VEHICLES_PER_SITL
        specs = [self._sitl_spec(v) for v in launched]
        groups = [list(range(k, min(k + per, len(specs)))) for k in range(0, len(specs), per)]
        started = self.fleet.launch_groups([[specs[i] for i in g] for g in groups])
        conns: dict[str, str] = {}
        for group, group_conns in zip(groups, started, strict=True):
            others = len(group) - 1
            shared = f", shared with {others} other vehicle{'s' * (others > 1)}" if others else ""
            for i, conn in zip(group, group_conns, strict=True):
                vid = launched[i].id
                conns[vid] = conn
                self.event(vid, "launch", f"SITL started (pid {self.fleet.pid(vid)}{shared}) on {conn}")
        return conns

    def _connection_for(self, v: RunVehicle, launched: dict[str, str]) -> str:
        if v.id in self.opt.connect:
            return self.opt.connect[v.id]
        if v.id in launched:
            return launched[v.id]
        if v.spec.connection == "launch":
            raise RunError(
                f"vehicle {v.id!r}: --attach needs a connection string in the mission "
                '(connection = "tcp:HOST:PORT"), or pass --connect'
            )
        return v.spec.connection

    def _defaults_args(self, v: RunVehicle) -> list[str]:
        """``--defaults FILE`` with the vehicle's preset and overrides (none under ``ideal``: the SITL's
        own defaults are today's behaviour, so nothing is written and nothing changes)."""
        values = self.mission.sitl_defaults(v.id)
        if not values:
            return []
        directory = self.params_dir if self.params_dir is not None else Path(".")
        directory.mkdir(parents=True, exist_ok=True)
        path = directory / SITL_PARM.format(vehicle=v.id)
        preset = self.mission.environment.preset
        lines = [f"# {self.mission.name}: vehicle {v.id}, [environment] preset {preset}"]
        lines += [f"{name} {value:.9g}" for name, value in values.items()]
        path.write_text("\n".join(lines) + "\n", encoding="utf-8")
        return [f"--defaults={path.resolve()}"]

    def connect(self) -> None:
        launched = self.launch()
        for v in self.vehicles.values():
            conn = self._connection_for(v, launched)
            v.link = VehicleLink(conn)
        h = self.mission.home
        for v in self.vehicles.values():
            lat, lon = home_of(h.lat_deg, h.lon_deg, v.spec.start.north_m, v.spec.start.east_m)
            v.home = (round(lat, 9), round(lon, 9), round(h.alt_m, 3))  # as the SITL's --home has it
            v.truth_wanted = wants_truth(self.mission.sitl_defaults(v.id))
        for v in self.vehicles.values():
            v.mav.wait_heartbeat(20.0)
            # Only the streams the loop reads (position, attitude, landed state, and the simulator's truth
            # for a vehicle on its EKF): less to encode, send and parse every frame; the numbers are
            # unchanged.
            v.mav.use_streams(ground_station_streams(self.clock.dt_s, truth=v.truth_wanted))
            self.event(v.id, "connect", f"connected (sysid {v.mav.target_system})")

    # ----------------------------------------------------------------- arm
    def arm(self) -> None:
        dt_s = self.clock.dt_s
        pending = set(self.vehicles)
        last = ""
        for frame in range(int(ARM_WITHIN_S / dt_s)):
            if frame % int(1.0 / dt_s) == 1:
                for vid in sorted(pending):
                    link = self.vehicles[vid].mav
                    try:
                        if link.mode_name() != "GUIDED":
                            link.set_mode("GUIDED")
                            self.event(vid, "mode", "GUIDED")
                        link.arm()
                        pending.discard(vid)
                        self.event(vid, "arm", "armed")
                    except LinkError as exc:
                        last = str(exc)
            if not pending:
                break
            self.clock.frame({vid: v.mav.send_tick for vid, v in self.vehicles.items()})
        if pending:
            raise RunError(
                f"vehicles {sorted(pending)} did not arm within {ARM_WITHIN_S:.0f} s of sim time: {last}"
            )

    # ----------------------------------------------------------------- take-off
    def take_off(self) -> None:
        flying = [(v, v.spec.profile.flight) for v in self.vehicles.values()]
        flying = [(v, flight) for v, flight in flying if flight is not None]
        for v, flight in flying:
            altitude_m = v.spec.altitude_m or flight.default_altitude_m
            v.mav.takeoff(altitude_m)
            self.event(v.id, "takeoff", f"taking off to {altitude_m:.1f} m")
        # Flying vehicles climb on their own (a tick only advances their clock); the others are held.
        senders = {
            vid: v.mav.send_tick if v.spec.profile.flies else (lambda v=v: self._hold_setpoint(v))
            for vid, v in self.vehicles.items()
        }
        for _ in range(int(TAKEOFF_WITHIN_S / self.clock.dt_s)):
            climbing = [
                v
                for v, flight in flying
                if abs(-v.mav.telemetry.down_m - (v.spec.altitude_m or flight.default_altitude_m))
                > flight.takeoff_tolerance_m
            ]
            if not climbing:
                break
            self.clock.frame(senders)
        else:
            kinds = nouns((v.spec.vehicle_class for v, _ in flying), plural=True)
            raise RunError(
                f"{kinds} did not reach their altitude within {TAKEOFF_WITHIN_S:.0f} s of sim time"
            )

    @staticmethod
    def _hold_setpoint(v: RunVehicle) -> None:
        tel = v.mav.telemetry
        v.mav.send_position_yaw(tel.north_m, tel.east_m, tel.down_m, tel.yaw_rad)
