"""RC input as ArduPilot takes it (docs/reference/ardupilot.md §10), in-process: overrides and
MANUAL_CONTROL onto channels, stick positions with dead zones, the mode switch, and the modes that
fly the sticks (Rover MANUAL; Copter STABILIZE, ALT_HOLD, LOITER). Exact values are ArduPilot's
formulas worked by hand in each comment."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.firmware.copter import CopterMode
from autopilot.firmware.rover import RoverMode
from autopilot.rc import UINT16_MAX
from tests.autopilot import firmware_helpers as fh

GCS = 255
ALT_M = 10.0


def _rc(d: fh.Driver, **channels: int) -> None:
    """One RC_CHANNELS_OVERRIDE from the GCS: ch3=1600 ...; the others UINT16_MAX (left alone)."""
    values = [UINT16_MAX] * 8 + [0] * 10
    for name, v in channels.items():
        values[int(name[2:]) - 1] = v
    assert d.fw.rc_override(GCS, values)


def _hold(d: fh.Driver, steps: int, **channels: int) -> None:
    """Step with the sticks held, the override repeated every 0.1 s (MAVProxy sends them at 10 Hz)."""
    for k in range(steps):
        if k % 10 == 0:
            _rc(d, **channels)
        d.step()


def _ready(kind: str) -> fh.Driver:
    d = fh.Driver(kind)
    d.until_ekf_ready()
    d.texts()
    return d


def _flying_quad() -> fh.Driver:
    d = _ready("quad")
    fw = d.fw
    assert fw.set_mode(CopterMode.GUIDED) == fh.ACCEPTED and fw.arm() == fh.ACCEPTED
    assert d.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, ALT_M) == fh.ACCEPTED
    d.move(down_m=-ALT_M)
    d.step()
    d.texts()
    return d


def test_overrides_follow_the_mavlink_rules_and_only_sysid_mygcs_counts():
    d = _ready("asv")
    rc = d.fw.rc
    assert not d.fw.rc_override(254, [1600] * 18)  # not SYSID_MYGCS (255): ignored
    assert not rc.seen
    _rc(d, ch3=1600, ch9=1700)
    assert rc.pwm[2] == 1600 and rc.pwm[8] == 1700 and rc.pwm[0] == 0 and rc.seen
    _rc(d, ch3=0)  # channels 1-8: 0 releases; with no receiver the channel keeps its last value
    assert rc.pwm[2] == 1600
    values = [UINT16_MAX] * 8 + [0] * 10
    values[8] = UINT16_MAX - 1  # channels 9-18: UINT16_MAX-1 releases, 0 and UINT16_MAX leave alone
    d.fw.rc_override(GCS, values)
    assert rc.pwm[8] == 1700
    assert d.fw.failsafes.gcs_last_seen_s == d.t  # an override counts as a GCS heartbeat


def test_manual_control_maps_axes_onto_rcn_min_max_as_manual_override():
    q = _ready("quad")
    # Copter: y -> roll, x -> pitch reversed, z (0..1000) -> throttle, r -> yaw; pwm = MIN + (MAX-MIN) *
    # (v + offset) / scaler with MIN 1100, MAX 1900.
    assert q.fw.manual_control(GCS, 1, 1, (1000, -500, 250, 0))
    assert q.fw.rc.pwm[:4] == [1300, 1100, 1300, 1500]
    assert q.fw.manual_control(GCS, 1, 1, (0, 0, -1, 0))  # Copter ignores negative thrust ...
    assert q.fw.rc.pwm[:4] == [1300, 1100, 1300, 1500]  # ... the whole message
    assert not q.fw.manual_control(GCS, 2, 1, (0, 0, 500, 0))  # aimed at another vehicle
    b = _ready("asv")
    # Rover: y steers (channel 1), z is the throttle in -1000..1000 (channel 3), offset 1000, scaler 2000.
    assert b.fw.manual_control(GCS, 1, 1, (0, 500, -1000, 0))
    assert b.fw.rc.pwm[0] == 1700 and b.fw.rc.pwm[2] == 1100


def test_stick_positions_use_trim_dead_zone_and_reversal():
    d = _ready("asv")
    rc = d.fw.rc
    _rc(d, ch1=1520, ch3=1600)
    assert rc.angle(1) == 0.0  # inside the dead zone (RC1_DZ 30 on the boat) around 1500
    assert rc.angle(3) == pytest.approx((1600 - 1530) / (1900 - 1530))
    d.fw.params.set("RC3_REVERSED", 1)
    assert rc.angle(3) == pytest.approx(-(1600 - 1530) / (1900 - 1530))
    _rc(d, ch1=1000)  # below RC1_MIN: constrained to it
    assert rc.angle(1) == -1.0


def test_the_mode_switch_takes_a_band_after_200_ms():
    d = _ready("asv")
    fw = d.fw
    fw.params.set("MODE2", int(RoverMode.HOLD))
    fw.params.set("MODE5", int(RoverMode.LOITER))
    assert fw.set_mode(RoverMode.GUIDED) == fh.ACCEPTED
    # MODE_CH 8: 1231..1360 is the second band -> MODE2 (the throttle must be above FS_THR_VALUE: no
    # switch in an RC failsafe).
    _rc(d, ch3=1500, ch8=1295)
    d.step(19)  # 0.19 s: still debouncing
    assert fw.mode is RoverMode.GUIDED
    d.step(3)  # the first RC loop (the next step) starts the 200 ms: switched by 0.22 s
    assert fw.mode is RoverMode.HOLD
    _rc(d, ch3=1500, ch8=1685)  # the fifth band -> MODE5
    d.step(22)
    assert fw.mode is RoverMode.LOITER


def test_rover_manual_skid_steers_the_sticks():
    d = _ready("asv")
    fw = d.fw
    assert fw.set_mode(RoverMode.MANUAL) == fh.ACCEPTED and fw.arm() == fh.ACCEPTED
    assert d.step() == (0.0, 0.0)  # no RC: the thrusters rest
    _rc(d, ch3=1600)
    port, stbd = d.step()
    assert port == stbd == pytest.approx(100 * 70 / 370)  # MAVProxy's "rc 3 1600": both ahead, 18.9 %
    _rc(d, ch1=1900, ch3=1900)  # full right, full ahead: MOT_STR_THR_MIX 0.5 shares them fairly
    assert d.step() == pytest.approx((100.0, 0.0))


def test_copter_stabilize_throttle_mid_stick_is_the_hover_throttle():
    d = _flying_quad()
    fw = d.fw
    assert fw.set_mode(CopterMode.STABILIZE) == fh.ACCEPTED
    _rc(d, ch1=1500, ch2=1500, ch3=1500, ch4=1500)
    # get_pilot_desired_throttle: the stick's middle gives MOT_THST_HOVER.
    assert fw.pilot.throttle() == pytest.approx(fw.params.get("MOT_THST_HOVER"), abs=1e-9)
    _rc(d, ch1=1900)
    roll, pitch = fw.pilot.lean_angles()
    # Full right stick: ANGLE_MAX (45 deg) of roll, nothing on pitch (rc_input_to_roll_pitch).
    assert roll == pytest.approx(math.radians(45.0)) and pitch == 0.0


def test_copter_alt_hold_climbs_at_the_throttle_s_rate():
    d = _flying_quad()
    fw = d.fw
    assert fw.set_mode(CopterMode.ALT_HOLD) == fh.ACCEPTED
    _hold(d, 100, ch1=1500, ch2=1500, ch3=1500, ch4=1500)
    assert fw.reference.point[2] == pytest.approx(-ALT_M)  # the middle of the stick holds
    _hold(d, 100, ch3=1600)  # 1 s: the demand has slewed up at PILOT_ACCEL_Z (2.5 m/s^2) long before
    # get_pilot_desired_climb_rate: control_in 1000*(1600-1130)/770 = 610.4, mid 1000*(1500-1130)/770 =
    # 480.5, dead band THR_DZ 100 above it: 250 cm/s * (610.4-580.5)/(1000-580.5) = 17.8 cm/s.
    expected = 2.5 * ((1600 - 1130) / 770 - (370 / 770 + 0.1)) / (1 - (370 / 770 + 0.1))
    assert fw.pilot.climb_mps == pytest.approx(expected)
    before = fw.reference.point[2]
    _hold(d, 100, ch3=1600)
    assert before - fw.reference.point[2] == pytest.approx(expected * 1.0, rel=1e-9)


def test_copter_alt_hold_takes_off_from_the_ground_on_a_climb_demand_and_lands_again():
    d = _ready("quad")
    fw = d.fw
    assert fw.set_mode(CopterMode.ALT_HOLD) == fh.ACCEPTED and fw.arm() == fh.ACCEPTED
    _hold(d, 10, ch3=1500)
    assert not fw.flying  # the middle of the stick: no climb, the rotors idle
    _hold(d, 2, ch3=1900)
    assert fw.flying
    _hold(d, 99, ch3=1100)  # full down, on the ground, still: landed after a second
    assert fw.flying
    _hold(d, 3, ch3=1100)
    assert not fw.flying and fw.armed  # then DISARM_DELAY disarms it


def test_copter_loiter_sticks_ask_a_velocity_and_the_centre_brakes():
    d = _flying_quad()
    fw = d.fw
    assert fw.set_mode(CopterMode.LOITER) == fh.ACCEPTED
    _hold(d, 500, ch1=1500, ch2=1100, ch3=1500, ch4=1500)  # pitch stick forward, full
    vn, ve = fw.reference.velocity
    assert vn == pytest.approx(fw.params.get("LOIT_SPEED")) and ve == pytest.approx(0.0)  # facing north
    _rc(d, ch2=1500)
    d.move(vn_mps=5.0)
    d.step()
    assert fw.reference.velocity is None and fw.reference.goal[0] > d.state["north_m"]  # brakes ahead
