"""AUTO on both vehicle classes, go-to in GUIDED and the quad's attitude targets, in-process.

The firmware is driven with NavState objects (``firmware_helpers.Driver``): the vehicle is where the
test puts it, so each command's start, completion and the texts ArduPilot sends with them are checked
one step at a time (docs/reference/ardupilot.md §8.4-8.6). Positions are whole metres from home; a
waypoint counts as reached within WP_RADIUS (boat 1 m, quad 2 m), so the test moves the vehicle to
0.5 m from it.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.firmware.copter import CopterMode
from autopilot.firmware.rover import RoverMode
from autopilot.geodetic import DEFAULT_HOME, ned_to_geodetic
from autopilot.mission.executor import MissionState
from autopilot.mission.items import MISSION, MissionItem
from tests.autopilot import firmware_helpers as fh

C = mavlink
REL = C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


def at(seq: int, command: int, north: float = 0.0, east: float = 0.0, alt: float = 0.0, **kw) -> MissionItem:
    if north == 0 and east == 0:
        x = y = 0
    else:
        lat, lon, _ = ned_to_geodetic(DEFAULT_HOME, north, east, 0.0)
        x, y = int(round(lat * 1e7)), int(round(lon * 1e7))
    return MissionItem(seq, REL, command, x=x, y=y, z=alt, **kw)


def load(d: fh.Driver, *items: MissionItem) -> None:
    home = MissionItem(0, C.MAV_FRAME_GLOBAL, C.MAV_CMD_NAV_WAYPOINT)
    d.fw.missions.store.replace(MISSION, [home, *items])


def reached(d: fh.Driver) -> list[int]:
    out, d.fw.missions.reached = d.fw.missions.reached, []
    return out


# ---------------------------------------------------------------------------- Rover (the boat)
def _boat(*items: MissionItem) -> fh.Driver:
    d = fh.Driver("asv")
    d.until_ekf_ready()
    load(d, *items)
    assert d.fw.set_mode(RoverMode.GUIDED) == fh.ACCEPTED and d.fw.arm() == fh.ACCEPTED
    d.texts()
    return d


def test_boat_auto_is_refused_without_a_mission_and_not_armable():
    d = fh.Driver("asv")
    d.until_ekf_ready()
    assert d.fw.set_mode(RoverMode.AUTO) == fh.FAILED
    assert d.texts()[-1] == "Mode change to AUTO failed: no mission"
    load(d, at(1, C.MAV_CMD_NAV_WAYPOINT, 10, 0))
    assert d.fw.set_mode(RoverMode.AUTO) == fh.ACCEPTED
    assert d.fw.arm() == fh.FAILED and d.texts()[-1] == "PreArm: Mode not armable"


def test_boat_flies_waypoints_changes_speed_holds_then_completes_and_stops():
    d = _boat(
        at(1, C.MAV_CMD_NAV_WAYPOINT, 10, 0),
        MissionItem(2, C.MAV_FRAME_MISSION, C.MAV_CMD_DO_CHANGE_SPEED, param1=1, param2=0.8),
        at(3, C.MAV_CMD_NAV_WAYPOINT, 10, 10, param1=3),  # hold 3 s there
    )
    fw = d.fw
    assert fw.set_mode(RoverMode.AUTO) == fh.ACCEPTED
    d.step()
    assert d.texts() == ["Mission: 1 WP"] and fw.flight_mode.submode == "wp"
    assert fw.mode is RoverMode.AUTO and fw.missions.mission_current() == (1, 3, C.MISSION_STATE_ACTIVE, 1)
    d.move(north_m=9.5)
    d.step(2)  # one step to see it reached, one for the mission to move on
    assert d.texts() == ["Reached waypoint #1", "Mission: 2 ChangeSpeed", "speed: 0.8 m/s", "Mission: 3 WP"]
    assert fw.wp_speed_mps == 0.8 and reached(d) == [1, 2]  # DO_CHANGE_SPEED completes at once
    d.move(north_m=10.0, east_m=9.5)
    d.step(2)
    assert "Reached waypoint #3. Loiter for 3 seconds" in d.texts() and fw.flight_mode.submode == "loiter"
    assert reached(d) == []  # WP 3 holds for 3 s
    d.step(295)  # 2.95 s of the 3 s hold
    assert reached(d) == [] and fw.missions.executor.state == MissionState.RUNNING
    d.step(10)
    assert reached(d) == [3] and d.texts()[-1] == "Mission Complete"
    assert fw.missions.executor.state == MissionState.COMPLETE and fw.mode is RoverMode.AUTO
    assert fw.flight_mode.submode == "stop"  # MIS_DONE_BEHAVE 0 (hold): brake, then drift
    assert fw.missions.mission_current()[2] == C.MISSION_STATE_COMPLETE


def test_boat_passes_over_what_a_rover_cannot_do_and_loiters_at_the_end_when_told():
    d = _boat(at(1, C.MAV_CMD_NAV_TAKEOFF, alt=5), at(2, C.MAV_CMD_NAV_WAYPOINT, 4, 0))
    d.fw.params.set("MIS_DONE_BEHAVE", 1)
    assert d.fw.set_mode(RoverMode.AUTO) == fh.ACCEPTED
    d.step()
    assert d.texts() == ["Mission: 1 Takeoff", "Mission: 2 WP"]  # NAV_TAKEOFF is not a boat's
    d.move(north_m=4.0)
    d.step(3)
    assert d.texts()[-1] == "Mission Complete" and d.fw.flight_mode.submode == "loiter"


def test_boat_rtl_in_a_mission_goes_home_and_a_jump_repeats_the_leg():
    d = _boat(
        at(1, C.MAV_CMD_NAV_WAYPOINT, 6, 0),
        MissionItem(2, C.MAV_FRAME_MISSION, C.MAV_CMD_DO_JUMP, param1=1, param2=1),
        MissionItem(3, C.MAV_FRAME_MISSION, C.MAV_CMD_NAV_RETURN_TO_LAUNCH),
    )
    assert d.fw.set_mode(RoverMode.AUTO) == fh.ACCEPTED
    d.step()
    for _ in range(2):  # WP 1, jumped back to once
        d.move(north_m=6.0)
        d.step(2)
        d.move(north_m=0.0)
    assert "Mission: 2 Jump 1/1" in d.texts()
    assert d.fw.flight_mode.submode == "rtl" and d.fw.hold_point == (0.0, 0.0)
    d.step(3)
    assert reached(d) == [1, 1, 3] and d.texts()[-1] == "Mission Complete"


# ---------------------------------------------------------------------------- Copter
def _quad(*items: MissionItem, fly: bool = False) -> fh.Driver:
    d = fh.Driver("quad")
    d.until_ekf_ready()
    load(d, *items)
    assert d.fw.set_mode(CopterMode.GUIDED) == fh.ACCEPTED and d.fw.arm() == fh.ACCEPTED
    if fly:
        assert d.command(C.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10.0) == fh.ACCEPTED
        d.move(down_m=-10.0)
        d.step(200)  # the reference climbs 10 m at WPNAV_SPEED_UP 1.5 m/s: done within 8 s, and then some
    d.texts()
    return d


def test_quad_on_the_ground_needs_a_takeoff_first_and_waits_for_mission_start():
    d = _quad(at(1, C.MAV_CMD_NAV_WAYPOINT, 5, 0, 10))
    assert d.fw.set_mode(CopterMode.AUTO) == fh.FAILED
    assert d.texts() == ["Auto: Missing Takeoff Cmd", "Mode change to AUTO failed: Missing Takeoff Cmd"]
    load(d, at(1, C.MAV_CMD_NAV_TAKEOFF, alt=6), at(2, C.MAV_CMD_NAV_WAYPOINT, 5, 0, 6))
    assert d.fw.set_mode(CopterMode.AUTO) == fh.ACCEPTED
    d.step(50)
    assert not d.fw.flying and d.texts() == ["Mission: 1 Takeoff"]  # no throttle to raise: it waits
    assert d.command(C.MAV_CMD_MISSION_START, 1) == fh.DENIED  # a first item is not supported
    assert d.command(C.MAV_CMD_MISSION_START) == fh.ACCEPTED
    d.step()
    assert d.fw.flying and d.fw.reference.goal[2] == -6.0
    d.move(down_m=-6.0)
    d.step(500)
    assert reached(d) == [1] and d.fw.flight_mode.submode == "wp"


def test_quad_flies_through_a_waypoint_stops_at_the_last_and_loiters_in_auto():
    d = _quad(at(1, C.MAV_CMD_NAV_WAYPOINT, 5, 0, 10), at(2, C.MAV_CMD_NAV_WAYPOINT, 10, 0, 10), fly=True)
    fw = d.fw
    assert fw.set_mode(CopterMode.AUTO) == fh.ACCEPTED
    d.step()
    mode = fw.flight_mode
    assert mode.end_speed == fw.wp_speed_mps  # straight on to WP 2: no stop at WP 1
    d.step(500)  # the reference arrives at WP 1 (5 m at 2 m/s)
    assert reached(d) == [1] and "Reached command #1" in d.texts()
    goal = fw.reference.goal
    assert mode.end_speed == 0.0 and abs(goal[0] - 10.0) < 0.02 and abs(goal[1]) < 0.02  # WP 2, to stop at
    d.step(500)
    assert reached(d) == [], "the vehicle is not within WP_RADIUS of WP 2 yet"
    d.move(north_m=9.5)
    d.step(2)
    assert reached(d) == [2] and fw.missions.executor.state == MissionState.COMPLETE
    assert fw.mode is CopterMode.AUTO and mode.submode == "loiter" and fw.flying


def test_quad_lands_at_the_end_of_a_mission_and_disarms():
    d = _quad(at(1, C.MAV_CMD_NAV_LAND), fly=True)
    assert d.fw.set_mode(CopterMode.AUTO) == fh.ACCEPTED
    d.step()
    assert d.fw.flight_mode.submode == "land" and d.fw.landing
    d.move(down_m=-0.2, vd_mps=0.0)
    d.step(150)  # touchdown: below 0.5 m, still, for 1 s
    assert not d.fw.armed and "Land complete, disarming" in d.texts()


def test_reposition_needs_guided_or_the_change_mode_flag_and_goes_there():
    d = _quad(fly=True)
    fw = d.fw
    lat, lon, _ = ned_to_geodetic(DEFAULT_HOME, 20.0, 5.0, 0.0)
    x, y = float(int(lat * 1e7)), float(int(lon * 1e7))
    assert fw.set_mode(CopterMode.LOITER) == fh.ACCEPTED
    rel = C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    assert d.command(C.MAV_CMD_DO_REPOSITION, -1, 0, 0, math.nan, x, y, 15.0, frame=rel) == fh.DENIED
    flag = C.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
    assert d.command(C.MAV_CMD_DO_REPOSITION, -1, flag, 0, math.nan, x, y, 15.0, frame=rel) == fh.ACCEPTED
    assert fw.mode is CopterMode.GUIDED
    goal = fw.reference.goal
    assert abs(goal[0] - 20.0) < 0.02 and abs(goal[1] - 5.0) < 0.02 and goal[2] == -15.0  # 1e-7 deg ~ 1 cm
    assert d.command(C.MAV_CMD_DO_REPOSITION, -1, 0, 0, math.nan, 0, 0, 15.0, frame=rel) == fh.DENIED


def test_loiter_unlimited_as_a_command_is_loiter():
    d = _quad(fly=True)
    assert d.command(C.MAV_CMD_NAV_LOITER_UNLIM) == fh.ACCEPTED and d.fw.mode is CopterMode.LOITER


def _quaternion(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    cr, sr, cp, sp = math.cos(roll / 2), math.sin(roll / 2), math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def test_attitude_targets_are_flown_in_guided_refused_when_malformed_and_level_after_the_timeout():
    d = _quad(fly=True)
    fw = d.fw
    rates_ignored = (
        C.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
        | C.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
        | C.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE
    )
    q = _quaternion(0.1, -0.05, 0.3)
    assert fw.attitude_target(rates_ignored, q, (0, 0, 0), 0.75)
    sp = fw.attitude_sp
    assert abs(sp.roll_rad - 0.1) < 1e-9 and abs(sp.pitch_rad + 0.05) < 1e-9 and abs(sp.yaw_rad - 0.3) < 1e-9
    # thrust 0.75: half the climb speed
    assert abs(sp.climb_mps - 0.5 * fw.params.get("WPNAV_SPEED_UP")) < 1e-12
    assert not fw.attitude_target(rates_ignored, (0.9, 0, 0, 0), (0, 0, 0), 0.5)  # not a unit quaternion
    assert fw.attitude_sp is None and fw.target is None  # ArduCopter stops the vehicle
    assert not fw.attitude_target(
        rates_ignored | C.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE, q, (0, 0, 0), 0.5
    )
    assert fw.attitude_target(rates_ignored, q, (0, 0, 0), 0.5)
    d.step(int(fw.params.get("GUID_TIMEOUT") / fh.DT_S) + 2)
    assert fw.attitude_sp.roll_rad == 0.0 and fw.attitude_sp.pitch_rad == 0.0  # levelled
    assert fw.set_mode(CopterMode.LOITER) == fh.ACCEPTED and fw.attitude_sp is None
    assert not fw.attitude_target(rates_ignored, q, (0, 0, 0), 0.5)
    assert d.texts()[-1] == "Setpoint ignored: not in GUIDED (LOITER)"
