"""Every mode transition of the quadcopter's firmware (ArduCopter semantics), in-process.

The firmware is driven with NavState objects (``firmware_helpers.Driver``): no processes, no
sockets, no physics; the vehicle is wherever the test puts it. Positions and speeds are chosen so
that every expected value is exact (the braking distance v^2 / (2 WPNAV_ACCEL) with v = 1.5 m/s and
WPNAV_ACCEL = 1.5 m/s^2 is 0.75 m); where a count of 10 ms steps decides, the comment says why it is
that count.
"""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.firmware.copter import CopterMode
from tests.autopilot import firmware_helpers as fh

MODES = list(CopterMode)
# AUTO is refused ("no mission") from everywhere, so it can never be the mode a transition leaves.
REACHABLE = [m for m in MODES if m is not CopterMode.AUTO]
POSITION_MODES = {CopterMode.AUTO, CopterMode.GUIDED, CopterMode.LOITER, CopterMode.RTL, CopterMode.BRAKE}
ARMABLE = {CopterMode.STABILIZE, CopterMode.ALT_HOLD, CopterMode.GUIDED, CopterMode.LOITER}
GUIDED_FLAG = {
    CopterMode.AUTO,
    CopterMode.GUIDED,
    CopterMode.LOITER,
    CopterMode.RTL,
    CopterMode.LAND,
    CopterMode.BRAKE,
}
BRAKES = {CopterMode.GUIDED, CopterMode.LOITER, CopterMode.BRAKE}  # stop at WPNAV_ACCEL on entry
ALWAYS = mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
HERE = (3.0, -4.0)
ALT_M = 10.0
TAKEOFF = mavlink.MAV_CMD_NAV_TAKEOFF


def _name(mode: CopterMode) -> str:
    return mode.name


def _ground(armed: bool = False) -> fh.Driver:
    d = fh.Driver("quad")
    d.until_ekf_ready()
    d.move(north_m=HERE[0], east_m=HERE[1])
    if armed:
        assert d.fw.set_mode(CopterMode.GUIDED) == fh.ACCEPTED and d.fw.arm() == fh.ACCEPTED
    d.texts()
    return d


def _flying() -> fh.Driver:
    """Armed in GUIDED, taken off and at ALT_M above HERE, at rest."""
    d = _ground(armed=True)
    assert d.command(TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, ALT_M) == fh.ACCEPTED
    d.move(down_m=-ALT_M)
    d.step()
    assert d.fw.flying and not d.fw.taking_off
    d.texts()
    return d


def test_mode_numbers_are_ardupilot_copters_and_it_boots_in_stabilize():
    # The dialect's COPTER_MODE enum is ArduPilot's own table (ArduCopter/mode.h).
    for mode in CopterMode:
        assert int(mode) == getattr(mavlink, f"COPTER_MODE_{mode.name}"), mode
    assert fh.Driver("quad").fw.mode is CopterMode.STABILIZE


@pytest.mark.parametrize("dst", MODES, ids=_name)
@pytest.mark.parametrize("src", REACHABLE, ids=_name)
def test_every_transition_on_the_ground(src, dst):
    d = _ground()
    fw = d.fw
    assert fw.set_mode(src) == fh.ACCEPTED
    d.texts()
    result = fw.set_mode(dst)
    now = src if dst is CopterMode.AUTO else dst
    if dst is CopterMode.AUTO:
        assert result == fh.FAILED and d.texts() == ["Mode change to AUTO failed: no mission"]
    else:
        assert result == fh.ACCEPTED and d.texts() == []
    assert fw.mode is now and not fw.armed and not fw.flying
    flags = fw.base_mode()
    assert flags & ALWAYS == ALWAYS
    assert bool(flags & mavlink.MAV_MODE_FLAG_GUIDED_ENABLED) == (now in GUIDED_FLAG)
    assert not flags & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert fw.landed_state() == mavlink.MAV_LANDED_STATE_ON_GROUND
    assert fw.system_status() == mavlink.MAV_STATE_STANDBY


@pytest.mark.parametrize("dst", MODES, ids=_name)
@pytest.mark.parametrize("src", REACHABLE, ids=_name)
def test_every_transition_in_flight(src, dst):
    d = _flying()
    fw = d.fw
    assert fw.set_mode(src) == fh.ACCEPTED
    d.move(vn_mps=1.5)  # flying north at 1.5 m/s when the mode changes
    d.texts()
    result = fw.set_mode(dst)
    now = src if dst is CopterMode.AUTO else dst
    assert result == (fh.FAILED if dst is CopterMode.AUTO else fh.ACCEPTED)
    assert fw.mode is now and fw.armed and fw.flying and not fw.taking_off
    goal = fw.reference.goal
    if dst is src or dst is CopterMode.AUTO:
        assert goal == (HERE[0], HERE[1], -ALT_M)  # not entered again: nothing moved the goal
    elif dst in BRAKES:
        assert goal == (HERE[0] + 0.75, HERE[1], -ALT_M)  # stops 0.75 m on, at WPNAV_ACCEL
    else:
        assert goal == (HERE[0], HERE[1], -ALT_M)  # holds where it is
    landing = now is CopterMode.LAND
    assert fw.landing is landing
    in_air = mavlink.MAV_LANDED_STATE_LANDING if landing else mavlink.MAV_LANDED_STATE_IN_AIR
    assert fw.landed_state() == in_air
    assert fw.system_status() == mavlink.MAV_STATE_ACTIVE
    if now is CopterMode.RTL and dst is not src:
        assert fw.flight_mode.phase == "climb"


@pytest.mark.parametrize("dst", MODES, ids=_name)
def test_position_modes_are_refused_before_the_ekf_is_ready(dst):
    d = fh.Driver("quad")
    d.step()
    assert not d.fw.ekf_ready
    result = d.fw.set_mode(dst)
    if dst in POSITION_MODES:
        assert result == fh.FAILED and d.fw.mode is CopterMode.STABILIZE
        assert d.texts() == [f"Mode change to {dst.name} failed: requires position"]
    else:
        assert result == fh.ACCEPTED and d.fw.mode is dst  # LAND needs no position estimate


@pytest.mark.parametrize("mode", REACHABLE, ids=_name)
def test_arming_is_allowed_in_the_armable_modes_only(mode):
    d = _ground()
    assert d.fw.set_mode(mode) == fh.ACCEPTED
    if mode in ARMABLE:
        assert d.fw.arm() == fh.ACCEPTED and d.texts() == ["Arming motors"]
    else:
        assert d.fw.arm() == fh.FAILED and d.texts() == ["PreArm: Mode not armable"]


def test_arming_is_refused_when_leaning_past_25_degrees():
    # The limit is min(25 deg, ANGLE_MAX = 45 deg); 0.5 rad (28.6 deg) and 0.4 rad (22.9 deg) lie
    # either side of it.
    d = _ground()
    d.move(roll_rad=0.5)
    assert d.fw.arm() == fh.FAILED and d.texts() == ["PreArm: Leaning"]
    d.move(roll_rad=0.4)
    assert d.fw.arm() == fh.ACCEPTED


def test_disarm_is_refused_while_flying_unless_forced():
    d = _flying()
    assert d.fw.disarm() == fh.FAILED and d.fw.armed
    assert d.texts() == ["Disarm refused: vehicle is flying"]
    assert d.fw.disarm(force=True) == fh.ACCEPTED
    assert not d.fw.armed and not d.fw.flying and d.texts() == ["Disarming motors"]


def test_takeoff_needs_guided_armed_on_the_ground_and_a_sane_altitude():
    d = _ground()
    alt = (0, 0, 0, math.nan, math.nan, math.nan)
    assert d.fw.arm() == fh.ACCEPTED  # in STABILIZE
    d.texts()
    assert d.command(TAKEOFF, *alt, ALT_M) == fh.FAILED
    assert d.texts() == ["Takeoff: mode must be GUIDED"]
    assert d.fw.set_mode(CopterMode.GUIDED) == fh.ACCEPTED and d.fw.disarm() == fh.ACCEPTED
    d.texts()
    assert d.command(TAKEOFF, *alt, ALT_M) == fh.FAILED and d.texts() == ["Takeoff: not armed"]
    assert d.fw.arm() == fh.ACCEPTED
    d.texts()
    for bad in (0.0, -1.0, 1000.5, math.nan):
        assert d.command(TAKEOFF, *alt, bad) == fh.DENIED
        assert d.texts() == ["Takeoff: altitude must be in (0, 1000] m"]
    assert d.command(TAKEOFF, *alt, ALT_M, frame=mavlink.MAV_FRAME_GLOBAL) == fh.DENIED  # AMSL: not ours
    assert not d.fw.flying
    assert d.command(TAKEOFF, *alt, ALT_M, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT) == fh.ACCEPTED
    assert d.texts() == ["Takeoff to 10 m"] and d.fw.flying
    assert d.fw.reference.goal == (HERE[0], HERE[1], -ALT_M)
    assert d.command(TAKEOFF, *alt, ALT_M) == fh.FAILED and d.texts() == ["Takeoff: already flying"]


def test_takeoff_ends_at_95_percent_of_the_altitude():
    d = _ground(armed=True)
    assert d.command(TAKEOFF, 0, 0, 0, 0, 0, 0, ALT_M) == fh.ACCEPTED
    # 95 % of 10 m is 9.5 m: 9.4 m is still taking off, 9.6 m is in the air.
    d.move(down_m=-9.4)
    d.step()
    assert d.fw.landed_state() == mavlink.MAV_LANDED_STATE_TAKEOFF
    d.move(down_m=-9.6)
    d.step()
    assert d.fw.landed_state() == mavlink.MAV_LANDED_STATE_IN_AIR


def test_guided_targets_are_refused_before_takeoff():
    d = _ground(armed=True)
    assert not d.setpoint(fh.MASK_POSITION, pos=(5.0, 6.0, -3.0))
    assert d.texts() == ["Setpoint ignored: take off first"] and d.fw.target is None


def test_guided_position_target_sets_the_goal_and_does_not_time_out():
    d = _flying()
    assert d.setpoint(fh.MASK_POSITION, pos=(5.0, 6.0, -3.0))
    assert d.fw.reference.goal == (5.0, 6.0, -3.0)
    d.step(1000)  # 10 s, over three GUID_TIMEOUTs
    assert d.fw.target is not None and d.fw.reference.goal == (5.0, 6.0, -3.0)


def test_guided_velocity_target_times_out_into_a_braked_hold():
    d = _flying()
    fw = d.fw
    received_s = d.t
    assert d.setpoint(fh.MASK_VELOCITY, vel=(1.0, 0.0, 0.0))
    timeout_s = fw.params.get("GUID_TIMEOUT")
    # The target lasts GUID_TIMEOUT: still there one step before, gone one step after. (The
    # boundary step is left out: whether 300 steps of 10 ms sum to exactly 3 s depends on rounding.)
    d.step(round(timeout_s / fh.DT_S) - 1)
    assert d.t - received_s < timeout_s and fw.target is not None
    d.move(vn_mps=1.5)
    d.step(2)
    assert d.t - received_s > timeout_s
    assert fw.mode is CopterMode.GUIDED and fw.target is None
    assert d.texts() == ["Guided: target not received last 3 secs, stopping"]
    assert fw.reference.goal == (HERE[0] + 0.75, HERE[1], -ALT_M)
    t = fw.position_target()
    assert t is not None and (t.north_m, t.east_m, t.down_m) == fw.reference.goal


@pytest.mark.parametrize("mode", [CopterMode.STABILIZE, CopterMode.ALT_HOLD], ids=_name)
def test_stabilize_holds_no_position_alt_hold_holds_the_altitude_it_was_entered_at(mode):
    d = _flying()
    assert d.fw.set_mode(mode) == fh.ACCEPTED
    d.move(north_m=5.0, east_m=5.0, down_m=-12.0)
    d.step()
    # The reference follows the vehicle horizontally in both; ALT_HOLD keeps the altitude of entry.
    assert d.fw.reference.goal == (5.0, 5.0, -12.0 if mode is CopterMode.STABILIZE else -ALT_M)


def test_rtl_climbs_returns_and_lands_at_home():
    d = _flying()
    fw = d.fw
    d.move(north_m=20.0, east_m=10.0, down_m=-5.0)  # below RTL_ALT (15 m)
    assert d.command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH) == fh.ACCEPTED and fw.mode is CopterMode.RTL
    rtl = fw.flight_mode
    d.step()
    assert rtl.phase == "climbing" and fw.reference.goal == (20.0, 10.0, -15.0)
    start = d.steps
    while rtl.phase == "climbing" and d.steps - start < 2000:
        d.step()
    # The reference climbs 10 m at no more than WPNAV_SPEED_UP = 1.5 m/s: at least 6.67 s.
    assert rtl.phase == "return" and (d.steps - start) * fh.DT_S >= 10.0 / 1.5
    assert fw.reference.goal == (0.0, 0.0, -15.0)
    d.step(3000)  # the reference gets home (22.4 m at WP_SPEED = 2 m/s) well within 30 s ...
    assert fw.reference.reached() and rtl.phase == "return"  # ... but the vehicle is 22 m away
    d.move(north_m=0.5, east_m=0.0, down_m=-15.0)  # within 1 m of home
    d.step()
    assert rtl.phase == "land" and fw.landing
    assert fw.landed_state() == mavlink.MAV_LANDED_STATE_LANDING
    d.texts()
    d.move(down_m=-0.3)
    _touch_down(d)
    assert fw.mode is CopterMode.RTL and not fw.flying
    assert d.texts() == ["Land complete, disarming"]


def test_rtl_above_rtl_alt_keeps_its_altitude():
    d = _flying()
    d.move(down_m=-20.0)
    assert d.fw.set_mode(CopterMode.RTL) == fh.ACCEPTED
    d.step()
    assert d.fw.reference.goal == (HERE[0], HERE[1], -20.0)


def test_reselecting_rtl_keeps_its_phase():
    d = _flying()
    assert d.fw.set_mode(CopterMode.RTL) == fh.ACCEPTED
    d.step()
    assert d.fw.flight_mode.phase == "climbing"
    assert d.fw.set_mode(CopterMode.RTL) == fh.ACCEPTED
    assert d.fw.flight_mode.phase == "climbing"


def _touch_down(d: fh.Driver) -> None:
    """Touchdown needs 1 s below 0.5 m with |vd| < 0.1 m/s, counted by summing the 10 ms step:
    100 steps sum to 1.0000000000000007 s, so the 100th disarms and the 99th does not."""
    d.step(99)
    assert d.fw.armed
    d.step()
    assert not d.fw.armed


def test_land_disarms_on_touchdown():
    d = _flying()
    assert d.command(mavlink.MAV_CMD_NAV_LAND) == fh.ACCEPTED and d.fw.mode is CopterMode.LAND
    assert d.fw.landing and d.fw.landed_state() == mavlink.MAV_LANDED_STATE_LANDING
    d.move(down_m=-0.3)
    d.step(50)
    d.move(vd_mps=0.5)  # still coming down fast: the touchdown count starts again
    d.step()
    d.move(vd_mps=0.0)
    d.texts()
    _touch_down(d)
    assert not d.fw.flying and d.texts() == ["Land complete, disarming"]


@pytest.mark.parametrize("mode", [CopterMode.LAND, CopterMode.RTL], ids=_name)
def test_land_and_rtl_on_the_ground_disarm_at_once(mode):
    d = _ground(armed=True)
    assert d.fw.set_mode(mode) == fh.ACCEPTED
    assert d.step() == (0.0, 0.0, 0.0, 0.0)
    assert not d.fw.armed and d.texts() == ["Landed, disarming"]


def test_armed_on_the_ground_idles_then_disarms_without_takeoff():
    d = _ground(armed=True)
    fw = d.fw
    w = fw.params.get("MOT_SPIN_ARM") * fw.max_rotor_radps
    assert d.step() == (w, w, w, w)
    # DISARM_DELAY = 10 s, summed in 10 ms steps: 1000 steps sum to just under 10 s in floating
    # point, so the 1001st step (counted from arming) disarms.
    d.step(999)
    assert fw.armed
    d.step()
    assert not fw.armed and d.texts() == ["Disarming: no takeoff"]
