"""A coopsim mission exported to files and flown by real vehicles: MAVProxy loads the QGC WPL 110
file (``wp load``, ``wp list``, ``mode AUTO`` to the end) on the boat and the quad, pymavlink uploads
the QGroundControl .plan, and ``groundstation run --onboard`` flies the paths in AUTO.

The missions are small ones written here (a lawnmower: a 6 m line, a half circle of 10 m, the ASV's
smallest turn, and a line; 0.5 m/s), so a flight takes about 60 s of sim time; the SITLs run at
speed-up 10 (MAVProxy, pymavlink) or in lockstep (the onboard run). Budget: about 10 s wall per test.
"""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from groundstation.mission import parse_mission
from groundstation.mission.export import export_mission, read_plan, vehicle_items
from groundstation.run.onboard import OnboardRun
from groundstation.run.options import RunOptions
from tests.integration import mission_client as mc
from tests.integration import sitl_helpers as h
from tests.integration.test_mavproxy import MAVPROXY, _mavproxy_until, _say

mavlink = h.mavlink
HOME = (38.6936, -9.2232)


def _tiny(classes: tuple[str, ...]) -> dict:
    vehicles = []
    for i, cls in enumerate(classes):
        v = {"id": f"{cls}{i + 1}", "class": cls, "nominal_speed_mps": 0.5, "instance": i}
        v["params"] = "medusa" if cls == "asv" else "quad-cole2018"
        if cls == "quad":
            v["altitude_m"] = 5.0
        vehicles.append(v)
    guidance = {
        "asv": {"law": "cole2018", "k_p_e": 0.5, "k_i_e": 0.04, "curvature_ff_time_s": 2.7},
        "quad": {"law": "cole2018", "k_p_e": 2.0, "k_i_e": 1.0, "curvature_ff_time_s": 0.15},
    }
    return {
        "schema": 1,
        "name": "tiny_" + "_".join(classes),
        "description": "a small lawnmower for the export tests",
        "duration_s": 70.0,
        "home": {"lat_deg": HOME[0], "lon_deg": HOME[1]},
        "guidance": {c: guidance[c] for c in set(classes)},
        "path": {
            "builder": "multi_lawnmower",
            "swath_m": 6.0,
            "min_arc_diameter_m": 10.0,
            "lateral_offset_m": 2.0,
            "segments": 3,
        },
        "vehicles": vehicles,
    }


@pytest.mark.skipif(not MAVPROXY.exists(), reason="MAVProxy is not installed in this venv")
@pytest.mark.parametrize("vehicle", ["asv", "quad"])
def test_mavproxy_loads_an_exported_mission_lists_it_and_flies_it_to_the_end(processes, tmp_path, vehicle):
    mission = parse_mission(_tiny((vehicle,)), source="test")
    vid = mission.ids[0]
    (wpfile,) = export_mission(mission, tmp_path, ["waypoints"])
    items = vehicle_items(mission, vid)
    last_wp = len(items) - 2  # the final item is NAV_LOITER_UNLIM at the path's end
    sitl = h.start_sitl(processes, vehicle, "--speedup", "10", "--home", f"{HOME[0]},{HOME[1]},0,90")
    watch = h.connect(sitl.url, source_system=251)
    h.wait_ready_to_arm(watch)
    mp = processes.start(
        [
            sys.executable,
            str(MAVPROXY),
            f"--master=tcp:127.0.0.1:{sitl.tcp_port}",
            f"--state-basedir={tmp_path}",
            "--default-modules=mode,arm,cmdlong,wp",
        ],
        stdin=subprocess.PIPE,
        env={"PYTHONUNBUFFERED": "1"},
    )
    boot = "HOLD" if vehicle == "asv" else "STABILIZE"
    _mavproxy_until(mp, {"boot": rf"{boot}> Mode {boot}$"}, timeout_s=20.0)
    _say(mp, f"wp load {wpfile}")
    found, _ = _mavproxy_until(
        mp,
        {"sent": r"Sent all (\d+) waypoints", "ack": r"MISSION_ACK: TYPE_MISSION: ACCEPTED"},
        timeout_s=20.0,
    )
    assert int(found["sent"].group(1)) == len(items)
    _say(mp, "wp list")
    found, lines = _mavproxy_until(mp, {"saved": r"Saved (\d+) waypoints to"}, timeout_s=20.0)
    assert int(found["saved"].group(1)) == len(items)
    listed = [ln for ln in lines if re.match(r"^\d+ \d+ -?\d+\.\d+ -?\d+\.\d+", ln)]
    assert [int(ln.split()[0]) for ln in listed] == [it.command for it in items]  # wp list: command first
    if vehicle == "asv":
        _say(mp, "arm throttle")
        _mavproxy_until(mp, {"armed": r"\bARMED$"}, timeout_s=20.0)
        _say(mp, "mode AUTO")
    else:
        # On the ground a copter's AUTO waits for the throttle; MISSION_START lets it take off.
        _say(mp, "mode GUIDED")
        _mavproxy_until(mp, {"mode": r"GUIDED> Mode GUIDED$"}, timeout_s=20.0)
        _say(mp, "arm throttle")
        _mavproxy_until(mp, {"armed": r"\bARMED$"}, timeout_s=20.0)
        _say(mp, "long MISSION_START")
    reached_text = "Reached waypoint" if vehicle == "asv" else "Reached command"
    _mavproxy_until(mp, {"end": rf"AP: {reached_text} #{last_wp}$"}, timeout_s=60.0)
    # The vehicle's own account: every waypoint reached in order, then the final loiter is current.
    reached = []
    current = h.wait_msg(
        watch,
        ["MISSION_ITEM_REACHED", "MISSION_CURRENT"],
        lambda m: (
            (m.get_type() == "MISSION_ITEM_REACHED" and reached.append(m.seq))
            or (m.get_type() == "MISSION_CURRENT" and m.seq == len(items) - 1)
        ),
        timeout_s=20.0,
    )
    assert current.mission_state == mavlink.MISSION_STATE_ACTIVE and current.mission_mode == 1
    assert reached == sorted(reached) and reached[-1] == last_wp, reached  # in order, up to the last waypoint
    mp.stdin.close()


def test_a_pymavlink_upload_of_the_exported_plan_flies_the_quad_through_every_waypoint(processes, tmp_path):
    mission = parse_mission(_tiny(("quad",)), source="test")
    (plan,) = export_mission(mission, tmp_path, ["plan"])
    items = read_plan(plan)
    sitl = h.start_sitl(processes, "quad", "--speedup", "10", "--home", f"{HOME[0]},{HOME[1]},0,90")
    conn = h.connect(sitl.url)
    upload = [
        mc.item(seq, it.command, z=it.alt_m, frame=it.frame, params=it.params)
        | {"x": round(it.lat_deg * 1e7), "y": round(it.lon_deg * 1e7)}
        for seq, it in enumerate(items)
    ]
    assert mc.upload(conn, upload) == mavlink.MAV_MISSION_ACCEPTED
    down = mc.download(conn)
    assert [(m.command, m.x, m.y) for m in down[1:]] == [(u["command"], u["x"], u["y"]) for u in upload[1:]]
    h.wait_ready_to_arm(conn)
    assert h.set_mode(conn, h.COPTER["GUIDED"]) == mavlink.MAV_RESULT_ACCEPTED
    assert h.arm(conn) == mavlink.MAV_RESULT_ACCEPTED
    assert h.command(conn, mavlink.MAV_CMD_MISSION_START) == mavlink.MAV_RESULT_ACCEPTED
    wps = [seq for seq, it in enumerate(items) if it.command == mavlink.MAV_CMD_NAV_WAYPOINT and seq > 0]
    seen: list[int] = []
    h.wait_msg(conn, "MISSION_ITEM_REACHED", lambda m: seen.append(m.seq) or m.seq == wps[-1], timeout_s=60.0)
    assert [s for s in seen if s in wps] == wps  # each waypoint once, in order
    assert seen[0] == 1  # the takeoff first


def test_groundstation_run_onboard_flies_the_paths_in_auto_and_records_them(tmp_path):
    """The onboard run (lockstep) of a boat and a quad: the same outputs as path following, the vehicles
    in AUTO, nothing coordinating them."""
    mission = parse_mission(_tiny(("asv", "quad")), source="test")
    opts = RunOptions(clock="lockstep", port_base=None, out_dir=tmp_path, quiet=True, record=False)
    summary = OnboardRun(mission, opts).run()
    assert summary["coordination_law"] == "none (onboard AUTO)" and summary["lost"] == {}
    for vid, m in summary["vehicles"].items():
        assert m["max_abs_v_corr_mps"] == 0.0, vid
        # Each waypoint lies on the path and the boat switches to the next within WP_RADIUS (1 m): its
        # track stays well inside that; the quad's reference runs along the chords.
        assert m["max_cross_track_line_m"] < 0.5 and m["max_cross_track_arc_m"] < 0.5, (vid, m)
        assert m["completed_segments"] >= 2, (vid, m)  # the line and the arc; the last line may end short
    rows = (tmp_path / "timeseries.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * (int(round(mission.duration_s / 0.1)) + 1)  # a row per vehicle per frame
    events = (tmp_path / "events.csv").read_text()
    assert events.count("mission items uploaded; AUTO") == 2
