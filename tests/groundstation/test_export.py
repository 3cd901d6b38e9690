"""Exporting a mission's paths as vehicle missions (groundstation.mission.export): the chord rule,
the item layout, and the two file formats written and read back.

The chord-error check measures the real distance between each arc and its polyline on a fine grid
(every chord sampled at 200 points), so it does not trust the formula it checks.
"""

from __future__ import annotations

import json
import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from groundstation.mission import load_mission
from groundstation.mission.export import (
    arc_chord_count,
    chord_error_of,
    export_mission,
    path_points,
    read_plan,
    read_waypoints,
    vehicle_items,
)
from groundstation.mission.path import Arc, Line, Path
from tests.support import REPO

DEMO = REPO / "missions" / "asv2_quad2_lawnmower_modified.toml"
C = mavlink


def _distance_to_arc(arc: Arc, p: tuple[float, float]) -> float:
    return abs(math.hypot(p[0] - arc.centre[0], p[1] - arc.centre[1]) - arc.radius_m)


@pytest.mark.parametrize("radius", [2.0, 12.5, 40.0])
@pytest.mark.parametrize("sweep_deg", [30.0, 180.0, 300.0])
@pytest.mark.parametrize("error", [0.01, 0.1])
def test_every_point_of_the_polyline_is_within_the_chord_error_of_its_arc(radius, sweep_deg, error):
    arc = Arc((0.0, 0.0), radius, 0.3, math.radians(sweep_deg))
    path = Path([arc])
    points = path_points(path, error)
    n = arc_chord_count(arc, error)
    assert len(points) == n + 1 and points[0] == arc.start and points[-1] == arc.end
    worst = 0.0
    for a, b in zip(points, points[1:], strict=False):
        assert _distance_to_arc(arc, a) < 1e-9  # the waypoints lie on the arc
        for k in range(201):
            t = k / 200
            worst = max(worst, _distance_to_arc(arc, (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))))
    assert worst <= error + 1e-12
    assert abs(worst - chord_error_of(arc, n)) < 1e-6  # the sagitta is the worst point (mid-chord)
    if n > 1:  # and no more chords than needed: one fewer would break the bound
        assert chord_error_of(arc, n - 1) > error


def test_lines_keep_their_ends_and_nothing_else():
    path = Path([Line((0.0, 0.0), (0.0, 20.0)), Line((0.0, 20.0), (10.0, 20.0))])
    assert path_points(path) == [(0.0, 0.0), (0.0, 20.0), (10.0, 20.0)]


def test_vehicle_items_home_takeoff_speed_path_and_the_end():
    mission = load_mission(DEMO)
    boat = vehicle_items(mission, "asv1")
    quad = vehicle_items(mission, "quad1")
    assert boat[0].command == C.MAV_CMD_NAV_WAYPOINT and boat[0].frame == C.MAV_FRAME_GLOBAL
    assert [i.command for i in boat[1:3]] == [C.MAV_CMD_DO_CHANGE_SPEED, C.MAV_CMD_NAV_WAYPOINT]
    assert boat[1].params[:2] == (C.SPEED_TYPE_GROUNDSPEED, 0.25)
    assert [i.command for i in quad[1:3]] == [C.MAV_CMD_NAV_TAKEOFF, C.MAV_CMD_DO_CHANGE_SPEED]
    assert quad[1].alt_m == 10.0 and all(i.alt_m == 10.0 for i in quad[3:])
    assert boat[-1].command == quad[-1].command == C.MAV_CMD_NAV_LOITER_UNLIM  # end_behaviour "hold"
    path = mission.paths()["asv1"]
    assert len(boat) == 1 + 1 + len(path_points(path)) + 1


@pytest.mark.parametrize("fmt", ["plan", "waypoints"])
def test_files_read_back_as_the_items_written(tmp_path, fmt):
    mission = load_mission(DEMO)
    files = export_mission(mission, tmp_path, [fmt])
    assert [f.name for f in files] == [f"{mission.name}.{v}.{fmt}" for v in mission.ids]
    read = read_plan if fmt == "plan" else read_waypoints
    for vid, f in zip(mission.ids, files, strict=True):
        want, got = vehicle_items(mission, vid), read(f)
        assert [(i.command, i.frame) for i in got] == [(i.command, i.frame) for i in want]
        for a, b in zip(want, got, strict=True):
            assert abs(a.lat_deg - b.lat_deg) <= 5e-9 and abs(a.lon_deg - b.lon_deg) <= 5e-9  # %.8f
            assert abs(a.alt_m - b.alt_m) <= 5e-7 and all(
                abs(x - y) <= 5e-7 for x, y in zip(a.params, b.params, strict=True)
            )


def test_the_plan_has_the_keys_qgroundcontrol_requires(tmp_path):
    (f,) = export_mission(load_mission(DEMO), tmp_path, ["plan"])[:1]
    plan = json.loads(f.read_text())
    assert plan["fileType"] == "Plan" and plan["version"] == 1
    m = plan["mission"]
    # MissionController::_loadJsonMissionFileV2's required keys and types.
    assert isinstance(m["plannedHomePosition"], list) and len(m["plannedHomePosition"]) == 3
    assert isinstance(m["items"], list) and m["firmwareType"] == C.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert m["version"] == 2 and m["vehicleType"] == C.MAV_TYPE_SURFACE_BOAT
    for seq, it in enumerate(m["items"], start=1):
        assert it["type"] == "SimpleItem" and isinstance(it["autoContinue"], bool)
        assert len(it["params"]) == 7 and it["doJumpId"] == seq
    assert plan["geoFence"]["version"] == 2 and plan["rallyPoints"]["version"] == 2
