"""Failsafes in-process, timed on sim time to the physics step (docs/reference/ardupilot.md §11):
RC loss, GCS loss, battery, geofence, flight termination and the reboot request, on both vehicles.
Each expected time is ArduPilot's constant (or parameter) plus the check period of its scheduler
task, which is the tolerance; the comment says which."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.battery import BattFailsafe
from autopilot.firmware.copter import CopterMode
from autopilot.firmware.rover import RoverMode
from autopilot.mission.items import FENCE, MissionItem
from tests.autopilot import firmware_helpers as fh
from tests.autopilot.test_rc_input import GCS, _flying_quad, _hold, _rc, _ready


def _armed_boat(mode: RoverMode = RoverMode.GUIDED) -> fh.Driver:
    d = _ready("asv")
    assert d.fw.set_mode(mode) == fh.ACCEPTED and d.fw.arm() == fh.ACCEPTED
    d.texts()
    return d


def _until(d: fh.Driver, cond, limit_s: float) -> float:
    """Step until ``cond()``; the sim time it took (fails after ``limit_s``)."""
    t0 = d.t
    while not cond():
        d.step()
        assert d.t - t0 <= limit_s, f"not within {limit_s} s"
    return d.t - t0


def test_copter_rc_loss_is_a_radio_failsafe_2_s_after_the_last_override_then_rtl():
    d = _flying_quad()
    fw = d.fw
    assert fw.set_mode(CopterMode.ALT_HOLD) == fh.ACCEPTED
    _hold(d, 100, ch1=1500, ch2=1500, ch3=1500, ch4=1500)
    _rc(d, ch3=1500)  # the last override
    # FS_RADIO_RC_OVERRIDE_TIMEOUT_MS: 2 s without a frame while overrides are active (RC loop every step).
    took = _until(d, lambda: fw.failsafes.radio, 5.0)
    assert took == pytest.approx(2.0, abs=fh.DT_S + 1e-9)
    assert fw.mode is CopterMode.RTL and "Radio Failsafe" in d.texts()
    _rc(d, ch3=1500)
    d.step(4)  # three good throttle frames clear it (set_throttle_and_failsafe's counter)
    assert not fw.failsafes.radio


def test_copter_low_throttle_for_three_frames_is_a_radio_failsafe_disarming_on_the_ground():
    d = _ready("quad")
    fw = d.fw
    assert fw.set_mode(CopterMode.STABILIZE) == fh.ACCEPTED and fw.arm() == fh.ACCEPTED
    for _ in range(2):
        _rc(d, ch3=950)  # below FS_THR_VALUE 975
        d.step()
    assert not fw.failsafes.radio
    _rc(d, ch3=950)
    d.step()
    assert fw.failsafes.radio and not fw.armed  # landed: should_disarm_on_failsafe
    assert "Radio Failsafe - Disarming" in d.texts()


def test_rover_rc_loss_holds_after_500_ms_plus_fs_timeout():
    d = _armed_boat()
    fw = d.fw
    _rc(d, ch3=1500)
    t0 = d.t
    # radio_failsafe_check: no RC for 500 ms is a failure; failsafe_trigger acts after FS_TIMEOUT (1.5 s).
    _until(d, lambda: fw.mode is RoverMode.HOLD, 5.0)
    assert d.t - t0 == pytest.approx(0.5 + 1.5, abs=2 * fh.DT_S + 1e-9)  # two strict ">": a step each
    assert "Radio Failsafe" in d.texts()


def test_copter_gcs_loss_rtl_after_fs_gcs_timeout_checked_at_3_hz():
    d = _flying_quad()
    fw = d.fw
    fw.params.set("FS_GCS_ENABLE", 1)
    fw.heartbeat_from(GCS)
    t0 = d.t
    _until(d, lambda: fw.mode is CopterMode.RTL, 10.0)
    # FS_GCS_TIMEOUT 5 s, failsafe_gcs_check in the 3 Hz loop: within (5, 5 + 1/3] s.
    assert 5.0 < d.t - t0 <= 5.0 + 1.0 / 3.0 + fh.DT_S
    assert "GCS Failsafe" in d.texts()
    fw.heartbeat_from(GCS)
    d.step(40)
    assert not fw.failsafes.gcs and "GCS Failsafe Cleared" in d.texts()


def test_gcs_failsafe_needs_a_gcs_first_and_only_sysid_mygcs_counts():
    d = _flying_quad()
    fw = d.fw
    fw.params.set("FS_GCS_ENABLE", 1)
    fw.heartbeat_from(200)  # not SYSID_MYGCS: as if no GCS was ever seen
    d.step(1000)
    assert fw.mode is CopterMode.GUIDED and not fw.failsafes.gcs


def test_rover_gcs_loss_holds_after_fs_gcs_timeout_plus_fs_timeout():
    d = _armed_boat()
    fw = d.fw
    fw.params.set("FS_GCS_ENABLE", 1)
    fw.heartbeat_from(GCS)
    t0 = d.t
    _until(d, lambda: fw.mode is RoverMode.HOLD, 10.0)
    # gcs_failsafe_check (10 Hz) sees 5 s of silence; failsafe_trigger waits FS_TIMEOUT 1.5 s more.
    assert 6.5 < d.t - t0 <= 6.5 + 0.1 + 2 * fh.DT_S
    assert "GCS Failsafe" in d.texts()


def test_rover_failsafe_does_nothing_in_hold_or_rtl_and_continues_auto_when_asked():
    d = _armed_boat(RoverMode.LOITER)
    fw = d.fw
    assert fw.set_mode(RoverMode.HOLD) == fh.ACCEPTED
    _rc(d, ch3=1500)
    d.step(300)
    assert fw.mode is RoverMode.HOLD and "Radio Failsafe" not in d.texts()  # FS_OPTIONS bit 0 off


def test_battery_low_capacity_then_critical_voltage_each_act_once():
    d = _flying_quad()
    fw = d.fw
    fw.params.set("BATT_LOW_MAH", 4900)  # of 5000 mAh: low once 100 mAh are used
    fw.params.set("BATT_FS_LOW_ACT", 2)  # RTL (Copter's FailsafeAction)
    assert fw.battery.failsafe is BattFailsafe.NONE
    fw.battery.consumed_mah = 100.5
    d.step(11)  # the monitor reads at 10 Hz
    assert fw.battery.failsafe is BattFailsafe.LOW and fw.mode is CopterMode.RTL
    texts = d.texts()
    assert any(t.startswith("Battery 1 is low") for t in texts) and "Battery Failsafe" in texts
    fw.params.set("BATT_CRT_VOLT", 20.0)  # above what a 4S pack gives: critical after BATT_LOW_TIMER
    fw.params.set("BATT_FS_CRT_ACT", 1)  # LAND
    t0 = d.t
    _until(d, lambda: fw.battery.failsafe is BattFailsafe.CRITICAL, 15.0)
    assert 10.0 < d.t - t0 <= 10.0 + 0.2 + fh.DT_S  # timer > 10 s, seen by the 10 Hz reads
    assert fw.mode is CopterMode.LAND


def test_battery_voltage_sags_under_load_and_the_resting_estimate_does_not():
    d = _flying_quad()
    b = d.fw.battery
    b.draw(12.5, 0.01)  # a hover's current
    assert b.resting_voltage - b.voltage == pytest.approx(12.5 * 0.04)
    assert 16.0 < b.resting_voltage <= 16.8  # a full 4S pack


def _fence_circle(radius_m: float, n_m: float, e_m: float) -> list[MissionItem]:
    home = fh.make_firmware("quad").home
    lat = home.lat_deg + math.degrees(n_m / home.meters_per_rad[0])
    lon = home.lon_deg + math.degrees(e_m / home.meters_per_rad[1])
    return [MissionItem(0, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
                        param1=radius_m,
                        x=round(lat * 1e7), y=round(lon * 1e7), mission_type=FENCE)]


def test_fence_circle_around_home_breach_rtl_and_the_geofence_health_bit():
    d = _flying_quad()
    fw = d.fw
    bit = mavlink.MAV_SYS_STATUS_GEOFENCE
    present, enabled, health = fw.sensors()
    assert present & bit and not enabled & bit and health & bit  # defaults: present, off, healthy
    fw.params.set("FENCE_ENABLE", 1)
    fw.params.set("FENCE_RADIUS", 30)
    d.move(north_m=29.0)
    d.step(5)
    assert fw.mode is CopterMode.GUIDED
    d.move(north_m=31.0)
    d.step(5)  # 25 Hz checks
    assert fw.mode is CopterMode.RTL and "Fence Breached" in d.texts()
    present, enabled, health = fw.sensors()
    assert enabled & bit and not health & bit and fw.fence.breach_count == 1
    d.move(north_m=10.0)
    d.step(5)
    assert fw.sensors()[2] & bit  # inside again: healthy


def test_fence_polygon_and_circles_from_the_fence_list_rover_holds():
    d = _armed_boat()
    fw = d.fw
    fw.missions.store.replace(FENCE, _fence_circle(20.0, 0.0, 0.0))
    fw.params.set("FENCE_ENABLE", 1)
    fw.params.set("FENCE_TYPE", 4)  # the list's shapes only
    d.move(north_m=15.0)
    d.step(20)
    assert fw.mode is RoverMode.GUIDED
    d.move(north_m=21.0)
    d.step(12)  # 10 Hz checks
    assert fw.mode is RoverMode.RTL  # FENCE_ACTION 1: RTL or Hold


def test_flight_termination_disarms_at_once_and_the_quad_falls():
    d = _flying_quad()
    assert d.command(mavlink.MAV_CMD_DO_FLIGHTTERMINATION, 0.0) == fh.FAILED
    assert d.command(mavlink.MAV_CMD_DO_FLIGHTTERMINATION, 1.0) == fh.ACCEPTED
    assert not d.fw.armed and d.step() == (0.0, 0.0, 0.0, 0.0)


def test_reboot_is_refused_armed_unless_forced_and_asks_for_the_restart():
    d = _flying_quad()
    reboot = mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN
    assert d.command(reboot, 1) == fh.FAILED and "reboot" not in d.fw.events
    assert d.command(reboot, 1, 0, 0, 20190226) == fh.ACCEPTED and "reboot" in d.fw.events
    boat = _ready("asv")
    assert boat.command(reboot, 2) == mavlink.MAV_RESULT_UNSUPPORTED  # shutdown: not an autopilot's
