"""A coopsim mission's paths as vehicle missions: QGroundControl ``.plan`` files and ArduPilot
``QGC WPL 110`` waypoint files, one per vehicle, and the MAVLink items an AUTO mode flies.

Each vehicle's mission (ArduPilot's layout, item 0 = home):

    0  home: the vehicle's start position (NAV_WAYPOINT, MAV_FRAME_GLOBAL, the mission home's altitude)
    1  NAV_TAKEOFF to the vehicle's altitude (flying classes only)
    .  DO_CHANGE_SPEED: the vehicle's nominal speed (ground speed)
    .  NAV_WAYPOINT at the path's start, then at the end of every line, and along every arc at the
       ends of equal chords (below)
    .  at the end: NAV_LOITER_UNLIM there (``end_behaviour = "hold"``: keep station / hover, as the
       ground station's hold) or NAV_LAND (``"land"``, flying classes)

Positions are latitude/longitude from the mission's home and each point's NED offset (the local
tangent plane of ``pymavlink.mavextra.gps_offset``, the same one the ground station launches SITLs
at), altitudes relative to home (MAV_FRAME_GLOBAL_RELATIVE_ALT).

**Chord error.** An arc of radius R is replaced by n equal chords with
n = ceil(|sweep| / (2 acos(1 - e / R))): a chord spanning an angle d lies at most R (1 - cos(d / 2))
(its sagitta) from the arc, so every point of the polyline is within ``e`` of the arc
(``chord_error_m``, 0.1 m by default) and the waypoints themselves lie on it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path as FsPath

from pymavlink import mavextra
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from groundstation.mission.path import Arc, Path, Point
from groundstation.mission.schema import Mission, VehicleSpec
from groundstation.outputs.metrics import strict_json

DEFAULT_CHORD_ERROR_M = 0.1
WPL_HEADER = "QGC WPL 110"
FORMATS = ("plan", "waypoints")
_FRAME_REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
_FRAME_ABS = mavlink.MAV_FRAME_GLOBAL
_QGC_ALT_RELATIVE = 1  # QGroundControl's AltitudeMode / globalPlanAltitudeMode "relative to launch"
_VEHICLE_TYPE = {"asv": mavlink.MAV_TYPE_SURFACE_BOAT, "quad": mavlink.MAV_TYPE_QUADROTOR}


@dataclass(frozen=True, slots=True)
class ExportItem:
    """One mission item: MISSION_ITEM's command, frame, params 1-4 and position (degrees, metres)."""

    command: int
    frame: int
    params: tuple[float, float, float, float]
    lat_deg: float
    lon_deg: float
    alt_m: float

    @property
    def has_position(self) -> bool:
        return self.command in (
            mavlink.MAV_CMD_NAV_WAYPOINT,
            mavlink.MAV_CMD_NAV_LOITER_UNLIM,
            mavlink.MAV_CMD_NAV_LAND,
        ) and not (self.lat_deg == 0 and self.lon_deg == 0)


def arc_chord_count(arc: Arc, chord_error_m: float) -> int:
    """Chords of ``arc`` needed for a polyline within ``chord_error_m`` of it (at least 1)."""
    if not chord_error_m > 0.0:
        raise ValueError(f"chord error {chord_error_m} m must be > 0")
    ratio = min(chord_error_m / arc.radius_m, 1.0)  # an error of a radius or more: any chord does
    max_angle = 2.0 * math.acos(1.0 - ratio)
    return max(1, math.ceil(abs(arc.sweep_rad) / max_angle - 1e-12))


def chord_error_of(arc: Arc, chords: int) -> float:
    """The largest distance between ``arc`` and its polyline of ``chords`` equal chords (the sagitta)."""
    return arc.radius_m * (1.0 - math.cos(abs(arc.sweep_rad) / chords / 2.0))


def path_points(path: Path, chord_error_m: float = DEFAULT_CHORD_ERROR_M) -> list[Point]:
    """The path as a polyline: its start, every line's end, every arc's chord ends."""
    points: list[Point] = [path.start]
    for seg in path.segments:
        if isinstance(seg, Arc):
            n = arc_chord_count(seg, chord_error_m)
            points.extend(seg.point_at(k / n) for k in range(1, n))
        points.append(seg.end)
    return points


def _latlon(mission: Mission, north_m: float, east_m: float) -> tuple[float, float]:
    lat, lon = mavextra.gps_offset(mission.home.lat_deg, mission.home.lon_deg, east_m, north_m)
    return float(lat), float(lon)


def vehicle_items(
    mission: Mission, vehicle_id: str, chord_error_m: float = DEFAULT_CHORD_ERROR_M
) -> list[ExportItem]:
    """The mission items of one vehicle (item 0 = home), as described in the module docstring."""
    spec: VehicleSpec = mission.vehicle(vehicle_id)
    path = mission.paths()[vehicle_id]
    flying = spec.profile.flies
    alt = (spec.altitude_m or spec.profile.flight.default_altitude_m) if flying else 0.0  # type: ignore[union-attr]
    lat0, lon0 = _latlon(mission, spec.start.north_m, spec.start.east_m)
    items = [
        ExportItem(mavlink.MAV_CMD_NAV_WAYPOINT, _FRAME_ABS, (0, 0, 0, 0), lat0, lon0, mission.home.alt_m)
    ]
    if flying:
        items.append(ExportItem(mavlink.MAV_CMD_NAV_TAKEOFF, _FRAME_REL, (0, 0, 0, 0), 0.0, 0.0, alt))
    speed = (mavlink.SPEED_TYPE_GROUNDSPEED, spec.nominal_speed_mps, -1.0, 0.0)
    items.append(ExportItem(mavlink.MAV_CMD_DO_CHANGE_SPEED, _FRAME_REL, speed, 0.0, 0.0, 0.0))
    for north, east in path_points(path, chord_error_m):
        lat, lon = _latlon(mission, north, east)
        items.append(ExportItem(mavlink.MAV_CMD_NAV_WAYPOINT, _FRAME_REL, (0, 0, 0, 0), lat, lon, alt))
    last = items[-1]
    if mission.end_behaviour == "land" and flying:
        items.append(
            ExportItem(mavlink.MAV_CMD_NAV_LAND, _FRAME_REL, (0, 0, 0, 0), last.lat_deg, last.lon_deg, 0.0)
        )
    else:
        items.append(
            ExportItem(
                mavlink.MAV_CMD_NAV_LOITER_UNLIM, _FRAME_REL, (0, 0, 0, 0), last.lat_deg, last.lon_deg, alt
            )
        )
    return items


# -------------------------------------------------------------------- files
def waypoints_text(items: Sequence[ExportItem]) -> str:
    """ArduPilot's "QGC WPL 110": a header, then seq, current, frame, command, p1-p4, lat, lon, alt,
    autocontinue, tab separated (pymavlink.mavwp's format; item 0 is home and the current one)."""
    lines = [WPL_HEADER]
    for seq, it in enumerate(items):
        p = "\t".join(f"{v:.6f}" for v in it.params)
        lines.append(
            f"{seq}\t{int(seq == 0)}\t{it.frame}\t{it.command}\t{p}\t{it.lat_deg:.8f}\t{it.lon_deg:.8f}\t"
            f"{it.alt_m:.6f}\t1"
        )
    return "\n".join(lines) + "\n"


def plan_json(items: Sequence[ExportItem], vehicle_class: str, cruise_speed_mps: float) -> dict:
    """A QGroundControl plan (fileType "Plan", mission version 2): item 0 becomes plannedHomePosition,
    the others SimpleItems with their seven params (QGC's MissionItem JSON; NaN would be null)."""
    home = items[0]
    simple = []
    for seq, it in enumerate(items[1:], start=1):
        simple.append(
            {
                "autoContinue": True,
                "command": it.command,
                "doJumpId": seq,
                "frame": it.frame,
                "params": [*it.params, it.lat_deg, it.lon_deg, it.alt_m],
                "type": "SimpleItem",
                **(
                    {"Altitude": it.alt_m, "AltitudeMode": _QGC_ALT_RELATIVE}
                    if it.frame == _FRAME_REL
                    else {}
                ),
            }
        )
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "QGroundControl",
        "mission": {
            "version": 2,
            "firmwareType": mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
            "vehicleType": _VEHICLE_TYPE.get(vehicle_class, mavlink.MAV_TYPE_GENERIC),
            "cruiseSpeed": cruise_speed_mps,
            "hoverSpeed": cruise_speed_mps,
            "globalPlanAltitudeMode": _QGC_ALT_RELATIVE,
            "plannedHomePosition": [home.lat_deg, home.lon_deg, home.alt_m],
            "items": simple,
        },
        "geoFence": {"version": 2, "circles": [], "polygons": []},
        "rallyPoints": {"version": 2, "points": []},
    }


def export_mission(
    mission: Mission,
    out_dir: FsPath,
    formats: Iterable[str] = FORMATS,
    chord_error_m: float = DEFAULT_CHORD_ERROR_M,
) -> list[FsPath]:
    """Write every vehicle's mission as ``<mission>.<vehicle>.plan`` / ``.waypoints``; returns the files."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for spec in mission.vehicles:
        items = vehicle_items(mission, spec.id, chord_error_m)
        stem = f"{mission.name}.{spec.id}"
        for fmt in formats:
            if fmt == "plan":
                path = out_dir / f"{stem}.plan"
                body = plan_json(items, spec.vehicle_class, spec.nominal_speed_mps)
                # QGroundControl writes an unused (NaN) parameter as null and reads null back as NaN.
                text = json.dumps(strict_json(body), indent=4, allow_nan=False)
                path.write_text(text + "\n", encoding="utf-8")
            elif fmt == "waypoints":
                path = out_dir / f"{stem}.waypoints"
                path.write_text(waypoints_text(items), encoding="utf-8")
            else:
                raise ValueError(f"format {fmt!r}: use one of {', '.join(FORMATS)}")
            written.append(path)
    return written


# -------------------------------------------------------------------- reading back
def read_waypoints(path: FsPath) -> list[ExportItem]:
    """Parse a QGC WPL 110 file (ours or anyone's) back into items."""
    lines = path.read_text(encoding="utf-8").splitlines()
    if not lines or not lines[0].startswith("QGC WPL 110"):
        raise ValueError(f"{path}: not a QGC WPL 110 file (first line {lines[0] if lines else ''!r})")
    items = []
    for n, line in enumerate(lines[1:], start=2):
        f = line.split("\t")
        if len(f) != 12:
            raise ValueError(f"{path}:{n}: {len(f)} fields, expected 12")
        p = tuple(float(v) for v in f[4:8])
        items.append(ExportItem(int(f[3]), int(f[2]), p, float(f[8]), float(f[9]), float(f[10])))  # type: ignore[arg-type]
    return items


def read_plan(path: FsPath) -> list[ExportItem]:
    """Parse a QGroundControl .plan back into items (plannedHomePosition as item 0)."""
    plan = json.loads(path.read_text(encoding="utf-8"))
    if plan.get("fileType") != "Plan":
        raise ValueError(f"{path}: fileType {plan.get('fileType')!r}, expected 'Plan'")
    m = plan["mission"]
    lat, lon, alt = m["plannedHomePosition"]
    items = [ExportItem(mavlink.MAV_CMD_NAV_WAYPOINT, _FRAME_ABS, (0, 0, 0, 0), lat, lon, alt)]
    for it in m["items"]:
        if it["type"] != "SimpleItem":
            raise ValueError(f"{path}: item type {it['type']!r}; only SimpleItem is read")
        p = [math.nan if v is None else float(v) for v in it["params"]]
        items.append(ExportItem(int(it["command"]), int(it["frame"]), tuple(p[:4]), p[4], p[5], p[6]))  # type: ignore[arg-type]
    return items


def export_from_args(args) -> int:  # noqa: ANN001 - argparse.Namespace
    """``groundstation export MISSION --format plan|waypoints|both --out DIR [--chord-error M]``."""
    import sys

    from groundstation.mission import MissionError, load_mission

    try:
        mission = load_mission(args.mission)
        formats = FORMATS if args.format == "both" else (args.format,)
        files = export_mission(mission, args.out, formats, args.chord_error)
    except (MissionError, ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    paths = mission.paths()
    for spec in mission.vehicles:
        arcs = [s for s in paths[spec.id].segments if isinstance(s, Arc)]
        worst = max((chord_error_of(a, arc_chord_count(a, args.chord_error)) for a in arcs), default=0.0)
        n = len(vehicle_items(mission, spec.id, args.chord_error))
        print(f"{spec.id}: {n} items, {len(arcs)} arcs as chords, largest chord error {worst * 1000:.1f} mm")
    for f in files:
        print(f"wrote {f}")
    return 0
