"""The mission as the ground station uses it: frozen dataclasses built by :mod:`groundstation.mission.reader`
(which validates every field) and read by the run loop."""

from __future__ import annotations

import math
import types
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from groundstation.coordination import (
    CoordinationSettings,
    Coordinator,
    LawGains,
    make_coordination_law,
    make_topology,
)
from groundstation.coordination.coordinator import NeighbourWindow
from groundstation.coordination.laws import NoneCoordGains
from groundstation.coordination.prediction import NO_MODEL, ProgressModel
from groundstation.coordination.schedule import Schedule
from groundstation.coordination.transitions import Transition, matched_loop, plan_profile
from groundstation.guidance import Cole2018Gains, Guidance, IlosGains, LosGains, make_guidance
from groundstation.mission.builders import lawnmower, multi_lawnmower, racetrack
from groundstation.mission.path import Arc, Line, Path, Segment
from groundstation.profiles import VEHICLE_CLASSES, VehicleProfile, vehicle_profile
from groundstation.safety.settings import SafetySettings


def min_turn_diameters_m() -> dict[str, float]:
    """Every class's minimum turn diameter [m], the default of a mission's [min_turn_diameter_m]."""
    return {c: vehicle_profile(c).min_turn_diameter_m for c in VEHICLE_CLASSES}


class MissionError(ValueError):
    """A mission file is invalid: the message names the file, the field, the value and the fix."""


@dataclass(frozen=True)
class Home:
    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0
    heading_deg: float = 0.0


@dataclass(frozen=True)
class StartPose:
    north_m: float
    east_m: float
    yaw_deg: float

    @property
    def yaw_rad(self) -> float:
        return math.radians(self.yaw_deg)


@dataclass(frozen=True)
class LineSpec:
    start: tuple[float, float]
    end: tuple[float, float]


@dataclass(frozen=True)
class ArcSpec:
    start: tuple[float, float]
    end: tuple[float, float]
    direction: str  # "cw" | "ccw", seen from above in NED (see groundstation.mission.path)
    centre: tuple[float, float] | None = None  # None: half circle about the midpoint


@dataclass(frozen=True)
class PathSpec:
    """Either explicit ``segments`` (builder "segments") or one of the builders with its parameters."""

    builder: str  # "segments" | "lawnmower" | "racetrack" | "multi_lawnmower"
    segments: tuple[LineSpec | ArcSpec, ...] = ()
    swath_m: float = 0.0
    arc_diameter_m: float = 0.0
    min_arc_diameter_m: float = 0.0
    lateral_offset_m: float = 0.0
    n_segments: int = 0
    start_north_m: float = 0.0
    start_east_m: float = 0.0
    heading_deg: float = 90.0
    first_turn: str = "ccw"
    n: int = 1  # multi_lawnmower: number of vehicles
    index: int = 1  # multi_lawnmower: this vehicle's j (1-based)

    def build(self) -> Path:
        start = (self.start_north_m, self.start_east_m)
        heading = math.radians(self.heading_deg)
        if self.builder == "segments":
            segs: list[Segment] = []
            for s in self.segments:
                if isinstance(s, LineSpec):
                    segs.append(Line(s.start, s.end))
                else:
                    segs.append(
                        Arc.from_endpoints(s.start, s.end, 1 if s.direction == "cw" else -1, s.centre)
                    )
            return Path(segs, tol_m=1e-3)
        if self.builder == "lawnmower":
            return lawnmower(
                self.swath_m, self.arc_diameter_m, self.n_segments, start, heading, self.first_turn
            )
        if self.builder == "racetrack":
            return racetrack(
                self.swath_m, self.arc_diameter_m, self.n_segments, start, heading, self.first_turn
            )
        paths = multi_lawnmower(
            self.n,
            self.swath_m,
            self.min_arc_diameter_m,
            self.lateral_offset_m,
            self.n_segments,
            start,
            heading,
            self.first_turn,
        )
        return paths[self.index - 1]


@dataclass(frozen=True)
class EnvironmentSpec:
    """``[vehicles.environment]``: what the vehicle's SITL simulates around it (``--current``, ``--wind``)."""

    current_ne_mps: tuple[float, float] = (0.0, 0.0)
    wind_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # SIM_* (or any) parameters for this vehicle's SITL, over the mission's preset and [environment.params].
    params: Mapping[str, float] = field(default_factory=lambda: types.MappingProxyType({}))

    def sitl_args(self) -> list[str]:
        """The SITL's command-line options for this environment (none for a calm one)."""
        args: list[str] = []
        # "--opt=value": a value starting with "-" would read as an option of its own.
        if any(self.current_ne_mps):
            args.append("--current=" + ",".join(f"{x:.6g}" for x in self.current_ne_mps))
        if any(self.wind_ned_mps):
            args.append("--wind=" + ",".join(f"{x:.6g}" for x in self.wind_ned_mps))
        return args


@dataclass(frozen=True)
class VehicleSpec:
    id: str
    vehicle_class: str  # a class of groundstation.profiles
    params: str  # parameter set name (the SITL's params/<name>.toml)
    nominal_speed_mps: float
    start: StartPose
    altitude_m: float | None  # flying classes only: height above home [m] (NED down = -altitude_m)
    connection: str  # "launch" or a mavutil connection string
    instance: int
    path: PathSpec
    segment_speeds_mps: tuple[float, ...] | None = None  # the nominal speed per segment (optional)
    environment: EnvironmentSpec = field(default_factory=EnvironmentSpec)

    @property
    def profile(self) -> VehicleProfile:
        return vehicle_profile(self.vehicle_class)


@dataclass(frozen=True)
class GuidanceSpec:
    law: str
    gains: Cole2018Gains | LosGains | IlosGains


@dataclass(frozen=True)
class TopologyWindow:
    """``[[coordination.topology_changes]]``: N_i from ``start_s`` (inclusive) to ``end_s`` (exclusive)."""

    start_s: float
    end_s: float
    topology: str
    neighbours: Mapping[str, tuple[str, ...]] = field(default_factory=lambda: types.MappingProxyType({}))


@dataclass(frozen=True)
class CoordinationSpec:
    """The ``[coordination]`` table: a law of ``groundstation.coordination.laws`` with its gains (the ones
    the mission left out derived from it), the settings every law shares (no table: no coordination),
    topology changes in time windows, and the loop's gain margin (groundstation.coordination.stability)."""

    law: str = "none"
    gains: LawGains = field(default_factory=NoneCoordGains)
    settings: CoordinationSettings = field(default_factory=CoordinationSettings)
    topology_windows: tuple[TopologyWindow, ...] = ()
    gain_margin: float = math.inf


@dataclass(frozen=True)
class BusSpec:
    """``[network.bus]``: how this mission's processes reach each other (docs/bus.md). Endpoints are
    Zenoh's (``tcp/10.0.0.1:7447``); the ``*_file`` keys are paths relative to the mission file, where
    ``{vehicle}`` stands for the process's vehicle id (``groundstation`` when it runs every vehicle)."""

    mode: str = "peer"
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    credentials_file: str | None = None
    tls_ca_file: str | None = None
    tls_cert_file: str | None = None
    tls_key_file: str | None = None


@dataclass(frozen=True)
class NetworkSpec:
    """The coordination bus's link model. ``loss`` is the ``[network.loss]`` table as the network model
    (``groundstation.coordination.netmodel.parse_loss``) reads it: ``{"kind": "none"}``,
    ``{"kind": "bernoulli", "p": ..}`` or ``{"kind": "gilbert_elliott", ...}``."""

    loss: Mapping[str, Any] = field(default_factory=lambda: types.MappingProxyType({"kind": "none"}))
    delay_ms: float = 0.0
    jitter_ms: float = 0.0
    seed: int = 0
    links: tuple[LinkSpec, ...] = ()  # per-link overrides, directed
    outages: tuple[OutageSpec, ...] = ()  # scheduled link outages
    bus: BusSpec = field(default_factory=BusSpec)

    @property
    def loss_kind(self) -> str:
        return str(self.loss["kind"])

    def loss_table(self) -> dict[str, Any]:
        return dict(self.loss)

    @property
    def worst_delay_s(self) -> float:
        """The largest delay + jitter of any link [s] (the stability bound's network delay)."""
        worst = self.delay_ms + self.jitter_ms
        for link in self.links:
            worst = max(worst, link.delay_ms + link.jitter_ms)
        return worst / 1000.0


@dataclass(frozen=True)
class LinkSpec:
    """``[[network.links]]``: the link model of one directed link sender -> receiver."""

    sender: str
    receiver: str
    loss: Mapping[str, Any]
    delay_ms: float
    jitter_ms: float


@dataclass(frozen=True)
class OutageSpec:
    """``[[network.outages]]``: every state sent on ``pairs`` (sender, receiver) from ``start_s`` to ``end_s``
    (sim time of the sender, end exclusive) is lost."""

    start_s: float
    end_s: float
    pairs: frozenset[tuple[str, str]]


@dataclass(frozen=True)
class ClockSpec:
    mode: str = "lockstep"
    speedup: float = 1.0  # K in "speedup" mode: sim time = K x wall time


@dataclass(frozen=True)
class Mission:
    name: str
    description: str
    source: str
    home: Home
    vehicles: tuple[VehicleSpec, ...]
    guidance: Mapping[str, GuidanceSpec]  # per vehicle class
    coordination: CoordinationSpec
    network: NetworkSpec
    clock: ClockSpec
    duration_s: float
    guidance_rate_hz: float = 10.0
    end_behaviour: str = "hold"
    allow_small_arcs: bool = False
    vehicles_per_sitl: int | None = None  # launched vehicles per SITL process; None: the launcher's default
    min_turn_diameter_m: Mapping[str, float] = field(
        default_factory=lambda: types.MappingProxyType(min_turn_diameters_m())
    )
    safety: SafetySettings = field(default_factory=SafetySettings)
    _paths: Mapping[str, Path] = field(default_factory=dict, repr=False, compare=False)
    _schedule: Schedule | None = field(default=None, repr=False, compare=False)
    # Filled on first use: each vehicle's planned speed-profile transitions and the progress model
    # they give (the agent flies them; every neighbour's coordinator and its event trigger predict with them).
    _speed_plans: dict[str, tuple[list[Transition], ProgressModel]] = field(
        default_factory=dict, repr=False, compare=False
    )
    environment: MissionEnvironment = field(default_factory=lambda: MissionEnvironment())

    def with_preset(self, preset: str) -> Mission:
        """The mission under another [environment] preset (``groundstation run --environment``)."""
        import dataclasses

        return dataclasses.replace(self, environment=dataclasses.replace(self.environment, preset=preset))

    def sitl_defaults(self, vehicle_id: str) -> dict[str, float]:
        """The parameters vehicle ``vehicle_id``'s SITL boots with (its .parm file): the preset, then
        [environment.params], then its own [vehicles.environment.params]."""
        from groundstation.mission.presets import presets

        values = dict(presets()[self.environment.preset])
        values.update(self.environment.params)
        values.update(self.vehicle(vehicle_id).environment.params)
        return values

    def fault_changes(self) -> list[tuple[float, str, str, float]]:
        """(mission time s, vehicle id, parameter, value) of every fault, by time (file order at a tie)."""
        faults = self.environment.faults
        rows = [(t, f.vehicle, name, value) for f in faults for t, name, value in f.changes()]
        return sorted(rows, key=lambda r: r[0])

    def paths(self) -> dict[str, Path]:
        """{vehicle id: Path}."""
        return dict(self._paths)

    def vehicle(self, vehicle_id: str) -> VehicleSpec:
        for v in self.vehicles:
            if v.id == vehicle_id:
                return v
        raise MissionError(f"{self.source}: no vehicle has id {vehicle_id!r}; known: {', '.join(self.ids)}")

    @property
    def ids(self) -> tuple[str, ...]:
        return tuple(v.id for v in self.vehicles)

    @property
    def classes(self) -> dict[str, str]:
        """{vehicle id: class}, in mission order."""
        return {v.id: v.vehicle_class for v in self.vehicles}

    def guidance_for(self, vehicle_id: str) -> GuidanceSpec:
        return self.guidance[self.vehicle(vehicle_id).vehicle_class]

    def neighbours(self) -> dict[str, tuple[str, ...]]:
        """N_i for every vehicle, from the mission's topology (outside any topology change window)."""
        s = self.coordination.settings
        topo = make_topology(s.topology, self.ids, s.neighbours or None)
        return {v: topo(v) for v in self.ids}

    def window_neighbours(self) -> list[tuple[float, float, dict[str, tuple[str, ...]]]]:
        """(start_s, end_s, N_i for every vehicle) of each topology change window."""
        out = []
        for w in self.coordination.topology_windows:
            topo = make_topology(w.topology, self.ids, w.neighbours or None)
            out.append((w.start_s, w.end_s, {v: topo(v) for v in self.ids}))
        return out

    def neighbours_at(self, time_s: float) -> dict[str, tuple[str, ...]]:
        """N_i for every vehicle at sim time ``time_s``."""
        for start, end, table in self.window_neighbours():
            if start <= time_s < end:
                return table
        return self.neighbours()

    def heard(self) -> dict[str, tuple[str, ...]]:
        """Every vehicle any vehicle coordinates with at some time (what its bus agent must hear)."""
        union = {v: dict.fromkeys(n) for v, n in self.neighbours().items()}
        for _start, _end, table in self.window_neighbours():
            for v, n in table.items():
                union[v].update(dict.fromkeys(n))
        return {v: tuple(n) for v, n in union.items()}

    @property
    def schedule(self) -> Schedule:
        """The fleet's common schedule (groundstation.coordination.schedule)."""
        if self._schedule is None:
            return build_schedule(self.vehicles, self._paths)
        return self._schedule

    @property
    def feed_forward(self) -> bool:
        """Whether the vehicles fly the schedule's speed profile."""
        return self.coordination.settings.feed_forward and self.coordination.law != "none"

    def _slowest_speed_loop(self) -> tuple[float, float]:
        # With the speed profile every vehicle's feed-forward is shaped to the fleet's slowest speed loop,
        # so all of them follow the start from rest and each change of the profile alike.
        return (
            max(s.profile.speed_dead_time_s for s in self.vehicles),
            max(s.profile.speed_time_constant_s for s in self.vehicles),
        )

    def speed_plan(self, vehicle_id: str) -> tuple[list[Transition], ProgressModel]:
        """The vehicle's speed-profile transitions, one per boundary, and its progress model (none
        without the profile); planned once per mission."""
        if vehicle_id not in self._speed_plans:
            if not self.feed_forward:
                self._speed_plans[vehicle_id] = ([], NO_MODEL)
            else:
                p = self.vehicle(vehicle_id).profile
                loop, _, _ = matched_loop(
                    p.speed_dead_time_s,
                    p.speed_time_constant_s,
                    p.speed_ramp_mps2,
                    p.max_speed_mps,
                    self._slowest_speed_loop(),
                )
                self._speed_plans[vehicle_id] = plan_profile(loop, self.schedule[vehicle_id])
        return self._speed_plans[vehicle_id]

    def progress_models(self) -> dict[str, ProgressModel]:
        """Every vehicle's progress model (groundstation.coordination.prediction)."""
        return {vid: self.speed_plan(vid)[1] for vid in self.ids}

    def agent_options(self, vehicle_id: str) -> dict[str, Any]:
        """The keyword arguments of ``VehicleAgent`` that come from the mission's coordination set-up."""
        v = self.vehicle(vehicle_id)
        feed_forward = self.feed_forward
        return {
            "timetable": self.schedule[vehicle_id],
            "feed_forward": feed_forward,
            "segment_speeds_mps": v.segment_speeds_mps,
            "match_speed_loop": self._slowest_speed_loop() if feed_forward else None,
            "speed_plan": self.speed_plan(vehicle_id),
        }

    def make_guidance(self, vehicle_id: str) -> Guidance:
        """A fresh guidance law for the vehicle, with its class's gains."""
        spec = self.guidance_for(vehicle_id)
        return make_guidance(spec.law, spec.gains)

    def make_coordinator(self, vehicle_id: str, max_speed_up_mps: float = math.inf) -> Coordinator:
        """A fresh coordinator for the vehicle: its own law instance, its nominal speed, its N_i and the
        progress tables; ``max_speed_up_mps`` bounds v_corr from above."""
        v = self.vehicle(vehicle_id)
        c = self.coordination
        windows = [
            NeighbourWindow(start, end, frozenset(table[vehicle_id]))
            for start, end, table in self.window_neighbours()
        ]
        return Coordinator(
            vehicle_id,
            make_coordination_law(c.law, c.gains),
            v.nominal_speed_mps,
            self.neighbours()[vehicle_id],
            self.progress_tables(),
            max_speed_up_mps,
            settings=c.settings,
            theta_max_s=self.schedule.total_s,
            windows=windows,
            reference_speed_mps=min(s.nominal_speed_mps for s in self.vehicles),
            progress_models=self.progress_models(),
        )

    def progress_tables(self, by: str | None = None) -> dict[str, tuple[float, ...]]:
        """Whole-path progress tables per vehicle (for ``Coordinator``); ``by`` defaults to the mission's
        ``whole_path`` setting ("count" when it is off)."""
        whole_path = self.coordination.settings.whole_path
        mode = by or (whole_path if whole_path != "off" else "count")
        return {vid: p.progress_table(mode) for vid, p in self._paths.items()}


def build_schedule(
    vehicles: tuple[VehicleSpec, ...] | list[VehicleSpec], paths: Mapping[str, Path]
) -> Schedule:
    """The fleet's schedule from each vehicle's path and its nominal (or per-segment) speeds."""
    lengths = {v.id: [seg.length_m for seg in paths[v.id].segments] for v in vehicles}
    speeds = {
        v.id: list(v.segment_speeds_mps)
        if v.segment_speeds_mps
        else [v.nominal_speed_mps] * len(lengths[v.id])
        for v in vehicles
    }
    return Schedule(lengths, speeds)


FAULT_KINDS = ("gnss_outage", "thruster_degraded", "rotor_degraded")


@dataclass(frozen=True)
class FaultSpec:
    """``[[environment.faults]]``: at mission time ``at_s`` (the first guidance frame at or after it),
    ``kind`` strikes ``vehicle`` for ``duration_s`` (None: to the end). Degraded faults multiply the
    thrust of the actuators in ``mask`` (SIM_ENGINE_FAIL bits) by ``factor``."""

    at_s: float
    vehicle: str
    kind: str
    duration_s: float | None = None
    factor: float = 1.0
    mask: int = 0

    def changes(self) -> list[tuple[float, str, float]]:
        """(mission time s, parameter, value) of the SITL parameter changes that make the fault."""
        from groundstation.mission.presets import ENGINE_FAIL_PARAM, ENGINE_MUL_PARAM, GNSS_ENABLE_PARAM

        end = None if self.duration_s is None else self.at_s + self.duration_s
        if self.kind == "gnss_outage":
            out = [(self.at_s, GNSS_ENABLE_PARAM, 0.0)]
            return out + ([(end, GNSS_ENABLE_PARAM, 1.0)] if end is not None else [])
        out = [(self.at_s, ENGINE_MUL_PARAM, self.factor), (self.at_s, ENGINE_FAIL_PARAM, float(self.mask))]
        return out + ([(end, ENGINE_FAIL_PARAM, 0.0)] if end is not None else [])


@dataclass(frozen=True)
class MissionEnvironment:
    """The top-level ``[environment]`` table: a preset (groundstation/mission/environment_presets.toml),
    parameters over it for every vehicle, and the faults."""

    preset: str = "ideal"
    params: Mapping[str, float] = field(default_factory=lambda: types.MappingProxyType({}))
    faults: tuple[FaultSpec, ...] = ()
