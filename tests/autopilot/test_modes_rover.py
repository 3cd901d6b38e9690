"""Every mode transition of the boat's firmware (ArduPilot Rover semantics), in-process.

The firmware is driven with NavState objects (``firmware_helpers.Driver``): no processes, no
sockets, no physics. Positions and times are chosen so that every expected value is exact (times
are whole 10 ms steps; compared values come from the same expressions the firmware evaluates), so
no assertion needs a tolerance; the one inequality bounds a quantity the test does not pin.
"""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.firmware.rover import RoverMode
from autopilot.pid import wrap_pi
from tests.autopilot import firmware_helpers as fh

MODES = list(RoverMode)
# AUTO is refused ("no mission") from everywhere, so it can never be the mode a transition leaves.
REACHABLE = [m for m in MODES if m is not RoverMode.AUTO]
POSITION_MODES = {RoverMode.LOITER, RoverMode.AUTO, RoverMode.RTL, RoverMode.GUIDED}
ARMABLE = {RoverMode.MANUAL, RoverMode.HOLD, RoverMode.LOITER, RoverMode.GUIDED}
AUTOPILOT = {RoverMode.LOITER, RoverMode.AUTO, RoverMode.RTL, RoverMode.GUIDED}  # GUIDED_ENABLED bit
HERE = (3.0, -4.0)


def _name(mode: RoverMode) -> str:
    return mode.name


def _expected_hold_point(mode: RoverMode) -> tuple[float, float] | None:
    """Where each mode keeps station right after it is entered with the boat at HERE."""
    return {RoverMode.LOITER: HERE, RoverMode.GUIDED: HERE, RoverMode.RTL: (0.0, 0.0)}.get(mode)


def _ready(armed: bool = False) -> fh.Driver:
    d = fh.Driver("asv")
    d.until_ekf_ready()
    d.move(north_m=HERE[0], east_m=HERE[1])
    if armed:
        assert d.fw.arm() == fh.ACCEPTED  # in HOLD, the boot mode
    d.texts()
    return d


def test_mode_numbers_are_ardupilot_rovers_and_it_boots_in_hold():
    # The dialect's ROVER_MODE enum is ArduPilot's own table (Rover/mode.h).
    for mode in RoverMode:
        assert int(mode) == getattr(mavlink, f"ROVER_MODE_{mode.name}"), mode
    assert fh.Driver("asv").fw.mode is RoverMode.HOLD


@pytest.mark.parametrize("armed", [False, True], ids=["disarmed", "armed"])
@pytest.mark.parametrize("dst", MODES, ids=_name)
@pytest.mark.parametrize("src", REACHABLE, ids=_name)
def test_every_transition_with_a_position_estimate(src, dst, armed):
    d = _ready(armed)
    fw = d.fw
    assert fw.set_mode(src) == fh.ACCEPTED
    d.texts()
    result = fw.set_mode(dst)
    now = src if dst is RoverMode.AUTO else dst
    if dst is RoverMode.AUTO:
        assert result == fh.FAILED
        assert d.texts() == ["Mode change to AUTO failed: no mission"]
    else:
        assert result == fh.ACCEPTED
        assert d.texts() == []
    assert fw.mode is now and fw.armed is armed  # a mode change never arms or disarms the boat
    assert fw.hold_point == _expected_hold_point(now)
    flags = fw.base_mode()
    assert bool(flags & mavlink.MAV_MODE_FLAG_GUIDED_ENABLED) == (now in AUTOPILOT)
    assert bool(flags & mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED) == (now is RoverMode.MANUAL)
    assert bool(flags & mavlink.MAV_MODE_FLAG_SAFETY_ARMED) == armed
    standby = not armed or now is RoverMode.HOLD
    assert fw.system_status() == (mavlink.MAV_STATE_STANDBY if standby else mavlink.MAV_STATE_ACTIVE)


@pytest.mark.parametrize("dst", MODES, ids=_name)
def test_position_modes_are_refused_before_the_ekf_is_ready(dst):
    d = fh.Driver("asv")
    d.step()
    assert not d.fw.ekf_ready
    d.texts()
    result = d.fw.set_mode(dst)
    if dst in POSITION_MODES:
        # The position check comes first: AUTO says "requires position", not "no mission".
        assert result == fh.FAILED and d.fw.mode is RoverMode.HOLD
        assert d.texts() == [f"Mode change to {dst.name} failed: requires position"]
    else:
        assert result == fh.ACCEPTED and d.fw.mode is dst


def test_reselecting_a_position_mode_after_losing_the_estimate_is_refused():
    d = _ready()
    assert d.fw.set_mode(RoverMode.GUIDED) == fh.ACCEPTED
    d.move(north_m=math.nan)
    assert d.fw.set_mode(RoverMode.GUIDED) == fh.FAILED and d.fw.mode is RoverMode.GUIDED
    assert d.texts() == ["Mode change to GUIDED failed: requires position"]
    assert d.fw.set_mode(RoverMode.HOLD) == fh.ACCEPTED


def test_reselecting_the_current_mode_does_not_enter_it_again():
    d = _ready()
    assert d.fw.set_mode(RoverMode.LOITER) == fh.ACCEPTED
    d.move(north_m=10.0, east_m=10.0)
    assert d.fw.set_mode(RoverMode.LOITER) == fh.ACCEPTED
    assert d.fw.hold_point == HERE  # not re-anchored where the boat is now


def test_unknown_mode_number_is_refused():
    d = _ready()
    assert d.fw.set_mode(42) == fh.FAILED and d.fw.mode is RoverMode.HOLD
    assert d.texts() == ["Unknown mode 42"]


@pytest.mark.parametrize("mode", REACHABLE, ids=_name)
def test_arming_is_allowed_in_the_armable_modes_only(mode):
    d = _ready()
    assert d.fw.set_mode(mode) == fh.ACCEPTED
    if mode in ARMABLE:
        assert d.fw.arm() == fh.ACCEPTED and d.fw.armed
        assert d.texts() == ["Throttle armed"]
    else:
        assert d.fw.arm() == fh.FAILED and not d.fw.armed
        assert d.texts() == ["PreArm: Mode not armable"]
        assert d.fw.arm(force=True) == fh.ACCEPTED and d.fw.armed


def test_arming_is_refused_before_the_ekf_is_ready():
    d = fh.Driver("asv")
    d.step()
    assert d.fw.arm() == fh.FAILED
    assert d.texts() == ["PreArm: EKF not ready (waiting for GPS)"]


def test_the_boat_may_always_disarm_even_moving():
    d = _ready(armed=True)
    assert d.fw.set_mode(RoverMode.GUIDED) == fh.ACCEPTED
    d.move(vn_mps=1.0)
    assert d.fw.disarm() == fh.ACCEPTED and not d.fw.armed
    assert d.texts() == ["Throttle disarmed"]


@pytest.mark.parametrize("mode", [RoverMode.LOITER, RoverMode.GUIDED], ids=_name)
def test_arming_reanchors_loiter_and_guided_where_the_boat_is(mode):
    d = _ready()
    assert d.fw.set_mode(mode) == fh.ACCEPTED
    d.move(north_m=10.0, east_m=2.0)
    assert d.fw.arm() == fh.ACCEPTED
    assert d.fw.hold_point == (10.0, 2.0)


def test_arming_keeps_a_guided_position_target():
    d = _ready()
    assert d.fw.set_mode(RoverMode.GUIDED) == fh.ACCEPTED
    assert d.setpoint(fh.MASK_POSITION, pos=(5.0, 6.0, 0.0))
    d.move(north_m=10.0, east_m=2.0)
    assert d.fw.arm() == fh.ACCEPTED
    assert d.fw.hold_point == (5.0, 6.0)


@pytest.mark.parametrize("mode", [RoverMode.MANUAL, RoverMode.HOLD], ids=_name)
def test_manual_and_hold_rest_the_thrusters_loiter_drives_back(mode):
    d = _ready(armed=True)
    assert d.fw.set_mode(RoverMode.LOITER) == fh.ACCEPTED
    d.move(north_m=HERE[0] - 10.0)  # 10 m south of the hold point, facing it (yaw 0 = north)
    assert any(abs(v) > 0.0 for v in d.step())
    assert d.fw.set_mode(mode) == fh.ACCEPTED
    assert d.step() == (0.0, 0.0)


def test_guided_targets_are_refused_outside_guided():
    d = _ready()
    assert d.fw.set_mode(RoverMode.LOITER) == fh.ACCEPTED
    assert not d.setpoint(fh.MASK_POSITION, pos=(5.0, 6.0, 0.0))
    assert d.texts() == ["Setpoint ignored: not in GUIDED (LOITER)"]
    assert d.fw.target is None


def test_leaving_guided_drops_the_target_reselecting_it_keeps_it():
    d = _ready()
    assert d.fw.set_mode(RoverMode.GUIDED) == fh.ACCEPTED
    assert d.setpoint(fh.MASK_POSITION, pos=(5.0, 6.0, 0.0))
    assert d.fw.set_mode(RoverMode.GUIDED) == fh.ACCEPTED and d.fw.target is not None
    assert d.fw.set_mode(RoverMode.LOITER) == fh.ACCEPTED
    assert d.fw.target is None and d.fw.hold_point == HERE


def test_guided_velocity_target_times_out_into_loiter():
    d = _ready(armed=True)
    fw = d.fw
    assert fw.set_mode(RoverMode.GUIDED) == fh.ACCEPTED
    received_s = d.t
    assert d.setpoint(fh.MASK_VELOCITY, vel=(0.5, 0.0, 0.0))
    timeout_s = fw.params.get("GUID_TIMEOUT")
    # The target lasts GUID_TIMEOUT: still there one step before, gone one step after. (The
    # boundary step is left out: whether 300 steps of 10 ms sum to exactly 3 s depends on rounding.)
    d.step(round(timeout_s / fh.DT_S) - 1)
    assert d.t - received_s < timeout_s and fw.mode is RoverMode.GUIDED
    d.move(north_m=7.0, east_m=1.0)
    d.step(2)
    assert d.t - received_s > timeout_s
    assert fw.mode is RoverMode.LOITER and fw.target is None
    assert fw.hold_point == (7.0, 1.0)  # loiters where the boat was when the target expired
    assert d.texts() == ["Guided: target not received last 3 secs, loitering"]


def test_guided_position_target_does_not_time_out():
    d = _ready(armed=True)
    assert d.fw.set_mode(RoverMode.GUIDED) == fh.ACCEPTED
    assert d.setpoint(fh.MASK_POSITION, pos=(5.0, 6.0, 0.0))
    d.step(1000)  # 10 s, over three GUID_TIMEOUTs
    assert d.fw.mode is RoverMode.GUIDED and d.fw.hold_point == (5.0, 6.0)
    t = d.fw.position_target()
    assert t is not None and (t.north_m, t.east_m) == (5.0, 6.0)


def test_rtl_keeps_station_at_home_and_reports_it():
    d = _ready(armed=True)
    assert d.command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH) == fh.ACCEPTED
    assert d.fw.mode is RoverMode.RTL
    t = d.fw.position_target()
    assert t is not None and (t.north_m, t.east_m) == (0.0, 0.0)
    assert d.fw.set_mode(RoverMode.HOLD) == fh.ACCEPTED
    assert d.fw.position_target() is None


def test_do_set_mode_needs_the_custom_mode_flag():
    d = _ready()
    custom = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert d.command(mavlink.MAV_CMD_DO_SET_MODE, 0, RoverMode.LOITER) == fh.DENIED
    assert d.fw.mode is RoverMode.HOLD
    assert d.command(mavlink.MAV_CMD_DO_SET_MODE, custom, RoverMode.LOITER) == fh.ACCEPTED
    assert d.fw.mode is RoverMode.LOITER


def test_turn_rate_target_integrates_from_the_heading_at_entry():
    d = _ready(armed=True)
    fw = d.fw
    rate = 0.5
    assert fw.set_mode(RoverMode.GUIDED) == fh.ACCEPTED
    assert d.setpoint(fh.MASK_VELOCITY_YAW_RATE, yaw_rate=rate)
    d.step(100)
    assert fw.nav_output.target_bearing_rad > 0.4  # 1 s at 0.5 rad/s from heading 0
    assert fw.set_mode(RoverMode.LOITER) == fh.ACCEPTED
    d.move(yaw_rad=1.0)
    assert fw.set_mode(RoverMode.GUIDED) == fh.ACCEPTED
    assert d.setpoint(fh.MASK_VELOCITY_YAW_RATE, yaw_rate=rate)
    d.step()
    # Entering GUIDED again starts from the boat's heading, not from where the last target left it
    # (the same expression as the firmware's, so equal to the last bit).
    assert fw.nav_output.target_bearing_rad == wrap_pi(1.0 + rate * fh.DT_S)
