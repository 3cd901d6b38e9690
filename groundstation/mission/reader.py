"""Mission files (TOML) -> frozen dataclasses, validated with errors that name the field, the value and
the fix. Every problem raises :class:`MissionError` (never a bare traceback from deep inside). The
``[coordination]``, ``[network]`` and ``[safety]`` tables are read in ``coordination_table``,
``network_table`` and ``safety_table``.

The format is documented in ``docs/missions.md``; the shipped missions are in ``missions/``. What the
reader allows is not listed here: the vehicle classes and their defaults come from
:mod:`groundstation.profiles`, the guidance laws and their gains from ``GUIDANCE_LAWS``, the coordination
laws, their keys and which are required from ``COORDINATION_LAWS`` and ``CoordinationSettings``.
"""

from __future__ import annotations

import math
import re
import tomllib
import types
from collections.abc import Mapping
from dataclasses import fields
from pathlib import Path as FsPath
from typing import Any

from groundstation.coordination import (
    make_topology,
)
from groundstation.guidance import GUIDANCE_LAWS, GuidanceError
from groundstation.mission.coordination_table import read_coordination
from groundstation.mission.environment_table import read_environment, read_params
from groundstation.mission.loop import finish_coordination
from groundstation.mission.network_table import read_network
from groundstation.mission.path import Arc, Path, PathError
from groundstation.mission.safety_table import read_safety
from groundstation.mission.schema import (
    ArcSpec,
    ClockSpec,
    EnvironmentSpec,
    GuidanceSpec,
    Home,
    LineSpec,
    Mission,
    MissionError,
    PathSpec,
    StartPose,
    VehicleSpec,
    build_schedule,
    min_turn_diameters_m,
)
from groundstation.mission.table import MAX_EXTENT_M, REQUIRED, Table, toml_type
from groundstation.profiles import SITL_PHYSICS_STEP_MS, VEHICLE_CLASSES, vehicle_profile

SCHEMA = 1
CLOCK_MODES = ("realtime", "speedup", "lockstep")
END_BEHAVIOURS = ("hold", "land")
BUILDERS = ("lawnmower", "racetrack", "multi_lawnmower")
_CONNECTION = re.compile(r"^(udp|udpin|udpout|tcp):([A-Za-z0-9][A-Za-z0-9.\-]*):(\d{1,5})$")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_\-]*$")
# Bounds beyond which a value is a typo, never a study (docs/missions.md, "What is checked").
MAX_DURATION_S = 7 * 24 * 3600.0  # a week of sim time
MAX_SEGMENTS = 1000  # per builder path
MAX_VEHICLES = 254  # MAVLink system ids 1..255, SYSID = instance + 1
MAX_VEHICLES_PER_SITL = MAX_VEHICLES  # a SITL process hosts up to every vehicle of a mission (sitl/host.py)
MAX_ALTITUDE_M = 1000.0  # the report flies 10 m; ArduPilot's FENCE_ALT_MAX defaults to 100 m
# ArduCopter drops a GUIDED velocity setpoint after 3 s without a new one: slower guidance is no
# guidance at all.
MIN_GUIDANCE_RATE_HZ = 1.0


def _read_segment(t: Table) -> LineSpec | ArcSpec:
    kind = t.string("type", choices=("line", "arc"))
    start = t.point("start")
    end = t.point("end")
    if kind == "line":
        t.finish()
        return LineSpec(start, end)
    direction = t.string("direction", choices=("cw", "ccw"))
    centre = t.point("centre", None)
    t.finish()
    return ArcSpec(start, end, direction, centre)


def _read_path(t: Table, shared: bool) -> PathSpec:
    if not t.has("builder"):
        raw = t.get("segments", REQUIRED, '[{ type = "line", start = [0.0, 0.0], end = [0.0, 20.0] }]')
        if not isinstance(raw, list) or not raw:
            raise t.error(
                "segments",
                f"expected a non-empty array of segment tables, got {toml_type(raw)} {raw!r}; or set "
                f"builder = one of {', '.join(BUILDERS)}",
            )
        segs = tuple(_read_segment(Table(s, f"{t.where}.segments[{k}]", t.source)) for k, s in enumerate(raw))
        t.finish()
        return PathSpec("segments", segments=segs)
    builder = t.string("builder", choices=BUILDERS)
    common: dict[str, Any] = {
        "swath_m": t.number("swath_m", example="20.0", above=0.0, max_value=MAX_EXTENT_M),
        "n_segments": t.integer("segments", example="5", min_value=1, max_value=MAX_SEGMENTS),
        "start_north_m": t.number("start_north_m", 0.0, min_value=-MAX_EXTENT_M, max_value=MAX_EXTENT_M),
        "start_east_m": t.number("start_east_m", 0.0, min_value=-MAX_EXTENT_M, max_value=MAX_EXTENT_M),
        "heading_deg": t.number("heading_deg", 90.0),
        "first_turn": t.string("first_turn", "ccw", choices=("ccw", "cw")),
    }
    if builder in ("lawnmower", "racetrack"):
        spec = PathSpec(
            builder,
            arc_diameter_m=t.number("arc_diameter_m", example="20.0", above=0.0, max_value=MAX_EXTENT_M),
            **common,
        )
    else:
        spec = PathSpec(
            builder,
            min_arc_diameter_m=t.number(
                "min_arc_diameter_m", example="25.0", above=0.0, max_value=MAX_EXTENT_M
            ),
            lateral_offset_m=t.number(
                "lateral_offset_m", example="5.0", min_value=0.0, max_value=MAX_EXTENT_M
            ),
            # In the shared [path] table n and index come from the vehicle list.
            n=1 if shared else t.integer("n", example="2", min_value=1, max_value=MAX_VEHICLES),
            index=1 if shared else t.integer("index", example="1", min_value=1),
            **common,
        )
        if spec.index > spec.n:
            raise t.error("index", f"{spec.index} is above n = {spec.n}; use 1..{spec.n}")
    t.finish()
    return spec


def _read_guidance(t: Table, vehicle_class: str) -> GuidanceSpec:
    profile = vehicle_profile(vehicle_class)
    law = t.string("law", profile.guidance_law, choices=tuple(GUIDANCE_LAWS))
    gains_cls = GUIDANCE_LAWS[law][0]
    base = profile.guidance_gains if law == profile.guidance_law else gains_cls()
    values: dict[str, Any] = {}
    for f in fields(gains_cls):
        if not t.has(f.name):
            continue
        if f.type in (bool, "bool"):
            values[f.name] = t.boolean(f.name)
        else:
            values[f.name] = t.number(f.name, min_value=0.0)
    t.finish(tuple(f.name for f in fields(gains_cls)))
    gains = gains_cls(**{**{f.name: getattr(base, f.name) for f in fields(gains_cls)}, **values})
    try:
        law_obj = GUIDANCE_LAWS[law][1]
        law_obj(gains)  # runs the law's own checks (e.g. lookahead > 0)
    except GuidanceError as exc:
        raise MissionError(f"{t.source}: {str(exc).replace(gains_cls.__name__, t.where)}") from None
    return GuidanceSpec(law, gains)


def _indefinite(noun: str) -> str:
    return f"{'an' if noun[:1].upper() in 'AEIOU' else 'a'} {noun}"


def _check_arcs(path: Path, v: VehicleSpec, where: str, source: str, limits: Mapping[str, float]) -> None:
    d_min = limits[v.vehicle_class]
    for k, seg in enumerate(path.segments):
        if isinstance(seg, Arc) and seg.diameter_m < d_min - 1e-9:
            raise MissionError(
                f"{source}: {where}.path: segment {k} is an arc of diameter {seg.diameter_m:g} m, "
                f"below the {v.vehicle_class} minimum turn diameter {d_min:g} m (report section 5.3); "
                f"use arcs of at least {d_min:g} m, lower min_turn_diameter_m.{v.vehicle_class}, "
                "or set allow_small_arcs = true for a deliberate turn-limit test"
            )


def parse_mission(data: dict[str, Any], source: str = "<mission>") -> Mission:
    """Validate a parsed TOML document and build the :class:`Mission`."""
    top = Table(data, "", source)
    schema = top.integer("schema", SCHEMA)
    if schema != SCHEMA:
        raise top.error("schema", f"{schema} is not supported; this ground station reads schema = {SCHEMA}")
    name = top.string("name", example='"my_mission"')
    if not _NAME.match(name):
        raise top.error("name", f"{name!r}: use letters, digits, '_' and '-' only (it is part of Zenoh keys)")
    description = top.string("description", "")
    duration_s = top.number("duration_s", example="600.0", above=0.0, max_value=MAX_DURATION_S)
    guidance_rate_hz = top.number(
        "guidance_rate_hz", 10.0, min_value=MIN_GUIDANCE_RATE_HZ, max_value=1000.0 / SITL_PHYSICS_STEP_MS
    )
    period_steps = 1000.0 / guidance_rate_hz / SITL_PHYSICS_STEP_MS
    if abs(period_steps - round(period_steps)) > 1e-9:
        good = ", ".join(f"{1000.0 / (SITL_PHYSICS_STEP_MS * n):g}" for n in (1, 2, 4, 5, 10, 20, 50, 100))
        raise top.error(
            "guidance_rate_hz",
            f"{guidance_rate_hz:g}: the guidance period must be a whole number of the SITL's "
            f"{SITL_PHYSICS_STEP_MS} ms physics steps (lockstep advances whole steps per frame); "
            f"use one of {good}",
        )
    end_behaviour = top.string("end_behaviour", "hold", choices=END_BEHAVIOURS)
    allow_small_arcs = top.boolean("allow_small_arcs", False)
    vehicles_per_sitl = top.integer(
        "vehicles_per_sitl", None, example="2", min_value=1, max_value=MAX_VEHICLES_PER_SITL
    )

    ht = top.table("home", required=True)
    assert ht is not None
    home = Home(
        ht.number("lat_deg", example="38.7", min_value=-90.0, max_value=90.0),
        ht.number("lon_deg", example="-9.3", min_value=-180.0, max_value=180.0),
        ht.number("alt_m", 0.0, min_value=-500.0, max_value=9000.0),
        ht.number("heading_deg", 0.0),
    )
    ht.finish()

    ct = top.table("clock")
    if ct is None:
        clock = ClockSpec()
    else:
        mode = ct.string("mode", "lockstep", choices=CLOCK_MODES)
        speedup = ct.number("speedup", 1.0, above=0.0) if mode == "speedup" else 1.0
        if mode != "speedup" and ct.has("speedup"):
            raise ct.error("speedup", f'only used with mode = "speedup" (mode is {mode!r}); remove it')
        ct.finish(("speedup",) if mode != "speedup" else ())
        clock = ClockSpec(mode, speedup)

    limits = min_turn_diameters_m()
    lt = top.table("min_turn_diameter_m")
    if lt is not None:
        for cls in VEHICLE_CLASSES:
            limits[cls] = lt.number(cls, limits[cls], above=0.0)
        lt.finish()

    shared_path_table = top.table("path")
    shared_path = _read_path(shared_path_table, shared=True) if shared_path_table is not None else None

    raw_vehicles = top.get("vehicles", REQUIRED, "[...] (one [[vehicles]] table per vehicle)")
    if not isinstance(raw_vehicles, list) or not raw_vehicles:
        raise top.error(
            "vehicles", f"expected one or more [[vehicles]] tables, got {toml_type(raw_vehicles)}"
        )
    pending: list[tuple[Table, dict[str, Any], PathSpec | None, str]] = []
    seen_ids: dict[str, int] = {}
    seen_instances: dict[int, str] = {}
    for k, raw in enumerate(raw_vehicles):
        vt = Table(raw, f"vehicles[{k}]", source)
        vid = vt.string("id", example='"asv1"')
        if not _NAME.match(vid):
            raise vt.error("id", f"{vid!r}: use letters, digits, '_' and '-' only (it is part of Zenoh keys)")
        if vid in seen_ids:
            raise vt.error(
                "id", f"{vid!r} is already used by vehicles[{seen_ids[vid]}]; give every vehicle its own id"
            )
        seen_ids[vid] = k
        vt.where = f"vehicles[{k}] ({vid})"
        vclass = vt.string("class", choices=tuple(VEHICLE_CLASSES))
        profile = vehicle_profile(vclass)
        params = vt.string("params", profile.params, example='"medusa"')
        if not _NAME.match(params):
            raise vt.error(
                "params", f"{params!r} is not a parameter set name; use letters, digits, '_' and '-'"
            )
        speed = vt.number("nominal_speed_mps", example="0.5", above=0.0, max_value=profile.max_speed_mps)
        connection = vt.string("connection", "launch", example='"launch"')
        if connection != "launch":
            m = _CONNECTION.match(connection)
            if m is None or not 1 <= int(m.group(3)) <= 65535:
                raise vt.error(
                    "connection",
                    f'{connection!r} is not a valid connection; use "launch" (start a SITL) or a mavutil '
                    "string udp:HOST:PORT, udpin:HOST:PORT, udpout:HOST:PORT or tcp:HOST:PORT "
                    '(e.g. "tcp:127.0.0.1:5760"), port 1-65535',
                )
        # SYSID_THISMAV = instance + 1, and MAVLink system ids stop at 255.
        instance = vt.integer("instance", k, min_value=0, max_value=254)
        if instance in seen_instances:
            raise vt.error(
                "instance",
                f"{instance} is already used by vehicle {seen_instances[instance]!r}; each needs its own",
            )
        seen_instances[instance] = vid
        if profile.flies:
            altitude = vt.number("altitude_m", example="10.0", above=0.0, max_value=MAX_ALTITUDE_M)
        else:
            if vt.has("altitude_m"):
                raise vt.error(
                    "altitude_m", f"{_indefinite(profile.noun)} stays on the surface; remove altitude_m"
                )
            altitude = None
        env = EnvironmentSpec()
        et = vt.table("environment")
        if et is not None:
            env = EnvironmentSpec(
                et.numbers("current_ne_mps", (0.0, 0.0), count=2, example="[0.1, 0.0]"),
                et.numbers("wind_ned_mps", (0.0, 0.0, 0.0), count=3, example="[2.0, 0.0, 0.0]"),
                read_params(et),
            )
            for key, feel, values in (
                ("current_ne_mps", "current", env.current_ne_mps),
                ("wind_ned_mps", "wind", env.wind_ned_mps),
            ):
                if any(values) and feel not in profile.environment:
                    feels = " and ".join(profile.environment) or "nothing"
                    raise et.error(
                        key,
                        f"{list(values)}: {_indefinite(profile.noun)} does not feel the {feel} in its SITL "
                        f"(it feels {feels}); remove {key}",
                    )
            et.finish()
        pt = vt.table("path")
        own_path = _read_path(pt, shared=False) if pt is not None else None
        if own_path is None and shared_path is None:
            raise vt.error(
                "path", "missing; add a [vehicles.path] table or a top-level [path] shared by all vehicles"
            )
        info = {
            "id": vid,
            "class": vclass,
            "params": params,
            "speed": speed,
            "connection": connection,
            "instance": instance,
            "altitude": altitude,
            "environment": env,
            "segment_speeds": vt.numbers(
                "segment_speeds_mps",
                None,
                example="[0.5, 0.3, 0.5]",
                above=0.0,
                max_value=profile.max_speed_mps,
            )
            if vt.has("segment_speeds_mps")
            else None,
        }
        pending.append((vt, info, own_path, vt.where))

    # The shared multi_lawnmower gives vehicle j (in file order among its users) the j-th lane.
    users = [i for i, p in enumerate(pending) if p[2] is None]
    vehicles: list[VehicleSpec] = []
    paths: dict[str, Path] = {}
    for i, (vt, info, own_path, where) in enumerate(pending):
        spec = own_path
        if spec is None:
            assert shared_path is not None
            spec = shared_path
            if spec.builder == "multi_lawnmower":
                spec = PathSpec(
                    **{
                        **{f.name: getattr(spec, f.name) for f in fields(PathSpec)},
                        "n": len(users),
                        "index": users.index(i) + 1,
                    }
                )
        try:
            path = spec.build()
        except PathError as exc:
            raise MissionError(f"{source}: {where}.path: {exc}") from None
        st = vt.table("start")
        if st is None:
            start = StartPose(path.start[0], path.start[1], math.degrees(path.start_heading_rad))
        else:
            start = StartPose(
                st.number("north_m", path.start[0], min_value=-MAX_EXTENT_M, max_value=MAX_EXTENT_M),
                st.number("east_m", path.start[1], min_value=-MAX_EXTENT_M, max_value=MAX_EXTENT_M),
                st.number("yaw_deg", math.degrees(path.start_heading_rad)),
            )
            st.finish()
        vt.finish()
        speeds = info["segment_speeds"]
        if speeds is not None and len(speeds) != len(path):
            raise MissionError(
                f"{source}: {where}.segment_speeds_mps: {len(speeds)} speeds for a path of {len(path)} "
                f"segments; give one speed per segment"
            )
        v = VehicleSpec(
            info["id"],
            info["class"],
            info["params"],
            info["speed"],
            start,
            info["altitude"],
            info["connection"],
            info["instance"],
            spec,
            speeds,
            info["environment"],
        )
        if not allow_small_arcs:
            _check_arcs(path, v, where, source, limits)
        vehicles.append(v)
        paths[v.id] = path

    ids = tuple(v.id for v in vehicles)
    gt = top.table("guidance")
    guidance: dict[str, GuidanceSpec] = {
        c: GuidanceSpec(vehicle_profile(c).guidance_law, vehicle_profile(c).guidance_gains)
        for c in VEHICLE_CLASSES
    }
    if gt is not None:
        for cls in VEHICLE_CLASSES:
            sub = gt.table(cls)
            if sub is not None:
                guidance[cls] = _read_guidance(sub, cls)
        gt.finish()

    coordination = read_coordination(
        top.table("coordination"), ids, {v.id: v.nominal_speed_mps for v in vehicles}
    )
    if coordination.settings.progress == "segment" and coordination.settings.whole_path == "count":
        counts = {len(p) for p in paths.values()}
        if len(counts) > 1:
            raise MissionError(
                f'{source}: coordination.whole_path: "count" needs the same number of segments on every path '
                f'(found {sorted(counts)}); use "length" or give every vehicle the same number of segments'
            )
    network = read_network(top.table("network"), ids)
    environment = read_environment(top.table("environment"), tuple(vehicles), duration_s)
    safety = read_safety(top.table("safety"))
    top.finish()
    schedule = build_schedule(vehicles, paths)
    topologies = [
        {v: make_topology(s.topology, ids, s.neighbours or None)(v) for v in ids}
        for s in [coordination.settings]
    ] + [
        {v: make_topology(w.topology, ids, w.neighbours or None)(v) for v in ids}
        for w in coordination.topology_windows
    ]
    coordination = finish_coordination(
        coordination, tuple(vehicles), paths, schedule, network, guidance_rate_hz, topologies, source
    )
    return Mission(
        name=name,
        description=description,
        source=source,
        home=home,
        vehicles=tuple(vehicles),
        guidance=types.MappingProxyType(guidance),
        coordination=coordination,
        network=network,
        clock=clock,
        duration_s=duration_s,
        guidance_rate_hz=guidance_rate_hz,
        end_behaviour=end_behaviour,
        allow_small_arcs=allow_small_arcs,
        vehicles_per_sitl=vehicles_per_sitl,
        min_turn_diameter_m=types.MappingProxyType(limits),
        safety=safety,
        _paths=types.MappingProxyType(paths),
        _schedule=schedule,
        environment=environment,
    )


def load_mission(path: str | FsPath) -> Mission:
    """Read and validate a mission file; every problem is a :class:`MissionError`."""
    p = FsPath(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise MissionError(
            f"{p}: no such mission file; check the path (shipped missions are in missions/)"
        ) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise MissionError(f"{p}: cannot read the mission file ({exc})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise MissionError(f"{p}: not valid TOML: {exc}; fix the syntax at that line") from None
    return parse_mission(data, str(p))


def shipped_missions(root: str | FsPath | None = None) -> list[FsPath]:
    """The mission files in ``missions/`` (next to the package in a checkout)."""
    base = FsPath(root) if root is not None else FsPath(__file__).resolve().parents[2] / "missions"
    return sorted(base.glob("*.toml"))
