"""Sensors + EKF + failsafes with the real physics, in one SITL runner (in-process, no sockets): the
GNSS outage reactions ArduPilot documents, the estimate on every navigation message and the truth
on SIM_STATE / SIMSTATE only.

ArduPilot's timing: EKF3 stops aiding about 7 s after the GPS is lost (ArduPilot PR #20729) and
ekf_check needs 10 bad checks at 10 Hz (1 s) before the failsafe: the reaction comes 8 s after the
last fused solution, within one check (0.1 s) and one GNSS period (0.1 s).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.estimation.ekf import NO_AID_TIMEOUT_S
from autopilot.firmware.copter import CopterMode
from autopilot.firmware.failsafe import EKF_CHECK_ITERATIONS_MAX, EKF_CHECK_S
from autopilot.firmware.rover import RoverMode
from autopilot.geodetic import DEFAULT_HOME, ned_to_geodetic
from autopilot.mavlink.messages import TelemetryMessages
from sitl.runner import SitlConfig, SitlRunner
from tests.integration import sitl_helpers as h

REACTION_S = NO_AID_TIMEOUT_S + EKF_CHECK_ITERATIONS_MAX * EKF_CHECK_S
TOLERANCE_S = 0.25  # one check period, one GNSS period, and the lag


def _runner(vehicle: str, **params: float) -> SitlRunner:
    r = SitlRunner(SitlConfig(vehicle=vehicle, lockstep=True, tcp_port=-1, udp_out=(), state_dir=""))
    for name, value in {"AHRS_EKF_TYPE": 3, **params}.items():
        assert r.firmware.params.set(name, value).accepted
    return r


def _run(r: SitlRunner, seconds: float) -> None:
    for _ in range(int(round(seconds / r.dt_s))):
        r.step()


def _until_mode(r: SitlRunner, mode, limit_s: float) -> float | None:
    for _ in range(int(round(limit_s / r.dt_s))):
        r.step()
        if r.firmware.mode == mode:
            return r.sim_time_s
    return None


def _hovering_quad(**params: float) -> SitlRunner:
    r = _runner("quad", **params)
    fw = r.firmware
    _run(r, 3.0)
    assert fw.ekf_ready
    assert fw.set_mode(CopterMode.GUIDED) == mavlink.MAV_RESULT_ACCEPTED
    assert fw.arm() == mavlink.MAV_RESULT_ACCEPTED
    nan = math.nan
    assert fw.command(mavlink.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, nan, nan, nan, 10.0), None) == 0
    _run(r, 12.0)
    return r


def test_quad_gnss_outage_lands_after_ekf3s_timeout_and_one_second_of_ekf_check():
    r = _hovering_quad()
    fw = r.firmware
    truth, est = fw.sim_truth, fw.nav
    assert truth is not est and -truth.down_m == pytest.approx(10.0, abs=1.0)
    fw.outbox.clear()
    assert fw.params.set("SIM_GPS1_ENABLE", 0).accepted
    last_fused = fw.ekf.last_gnss_fused_s
    landed_at = _until_mode(r, CopterMode.LAND, REACTION_S + 2.0)
    assert landed_at is not None
    assert landed_at - last_fused == pytest.approx(REACTION_S, abs=TOLERANCE_S)
    texts = [text for _, text in fw.outbox]
    assert "EKF variance" in texts and fw.failsafes.ekf
    assert fw.flight_mode.pause_until_s > r.sim_time_s  # LAND with ArduPilot's 4 s failsafe pause


def test_quad_fs_ekf_action_2_switches_to_alt_hold():
    r = _hovering_quad(FS_EKF_ACTION=2)
    r.firmware.params.set("SIM_GPS1_ENABLE", 0)
    assert _until_mode(r, CopterMode.ALT_HOLD, REACTION_S + 2.0) is not None


def test_boat_gnss_outage_holds_and_the_failsafe_clears_when_it_returns():
    r = _runner("asv")
    fw = r.firmware
    _run(r, 3.0)
    assert fw.set_mode(RoverMode.GUIDED) == mavlink.MAV_RESULT_ACCEPTED and fw.arm() == 0
    _run(r, 2.0)
    fw.params.set("SIM_GPS1_ENABLE", 0)
    last_fused = fw.ekf.last_gnss_fused_s
    held_at = _until_mode(r, RoverMode.HOLD, REACTION_S + 2.0)
    assert held_at is not None and held_at - last_fused == pytest.approx(REACTION_S, abs=TOLERANCE_S)
    assert "EKF failsafe" in [text for _, text in fw.outbox]
    fw.outbox.clear()
    fw.params.set("SIM_GPS1_ENABLE", 1)
    _run(r, 2.0)  # aiding again at once, then the count falls back to zero over 1 s
    assert not fw.failsafes.ekf and "EKF failsafe cleared" in [text for _, text in fw.outbox]


def test_prearm_waits_for_the_gnss_fix():
    r = _runner("quad", SIM_GPS1_LCKTIME=5.0)
    fw = r.firmware
    _run(r, 4.0)
    assert not fw.ekf_ready and fw.arm() == mavlink.MAV_RESULT_FAILED
    _run(r, 1.5)
    assert fw.ekf_ready


def test_navigation_messages_report_the_estimate_and_sim_state_the_truth():
    r = _hovering_quad()
    fw = r.firmware
    telemetry = TelemetryMessages(fw, 1, 0.0)
    mav = mavlink.MAVLink(None)
    now = r.sim_time_s
    truth, est = fw.sim_truth, fw.nav
    lpn = telemetry.build("LOCAL_POSITION_NED", mav, now)
    assert (lpn.x, lpn.y, lpn.z) == pytest.approx((est.north_m, est.east_m, est.down_m), abs=1e-4)
    att = telemetry.build("ATTITUDE", mav, now)
    assert att.roll == pytest.approx(est.roll_rad, abs=1e-6)
    sim = telemetry.build("SIM_STATE", mav, now)
    lat, lon, alt = ned_to_geodetic(fw.home, truth.north_m, truth.east_m, truth.down_m)
    assert (sim.lat_int, sim.lon_int) == (round(lat * 1e7), round(lon * 1e7))
    assert sim.alt == pytest.approx(alt, abs=1e-3) and sim.vn == pytest.approx(truth.vn_mps, abs=1e-5)
    assert sim.roll == pytest.approx(truth.roll_rad, abs=1e-6)
    simstate = telemetry.build("SIMSTATE", mav, now)
    assert simstate.lat == round(lat * 1e7) and simstate.yaw == pytest.approx(truth.yaw_rad, abs=1e-6)
    ekf = telemetry.build("EKF_STATUS_REPORT", mav, now)
    assert ekf.flags & mavlink.EKF_POS_HORIZ_ABS and 0.0 <= ekf.pos_horiz_variance < 0.8
    gps = telemetry.build("GPS_RAW_INT", mav, now)
    fix = fw.ekf.fix
    assert gps.fix_type == fix.fix_type == 3 and gps.satellites_visible == fix.satellites
    assert gps.h_acc == round(fix.h_acc_m * 1000)


def test_over_mavlink_param_set_switches_to_the_ekf_and_sim_state_keeps_the_truth(processes):
    """A real SITL process in lockstep: PARAM_SET AHRS_EKF_TYPE 3 turns the sensors on; the boat at
    rest stays exactly at home in SIM_STATE while LOCAL_POSITION_NED carries the estimate's GNSS error."""
    sitl = h.start_sitl(processes, "asv", "--lockstep")
    conn = h.connect(sitl.url)
    conn.mav.param_set_send(sitl.sysid, 1, b"AHRS_EKF_TYPE", 3, h.mavlink.MAV_PARAM_TYPE_INT8)
    assert h.wait_msg(conn, "PARAM_VALUE", lambda m: m.param_id == "AHRS_EKF_TYPE").param_value == 3
    h.wait_ready_to_arm(conn, lockstep=True)
    msgs = {}
    for _ in range(12):  # EKF_STATUS_REPORT streams at 1 Hz (EXTRA3)
        for m in h.frame_messages(conn):
            msgs[m.get_type()] = m
    sim, lpn = msgs["SIM_STATE"], msgs["LOCAL_POSITION_NED"]
    home = (round(DEFAULT_HOME.lat_deg * 1e7), round(DEFAULT_HOME.lon_deg * 1e7))
    assert (sim.lat_int, sim.lon_int) == home
    assert math.hypot(lpn.x, lpn.y) > 0.01  # the receiver's bias and noise, not the truth
    assert msgs["EKF_STATUS_REPORT"].flags & mavlink.EKF_POS_HORIZ_ABS
    assert processes.stop(sitl.proc) == 0


def test_sensor_parameters_survive_a_reboot_and_the_sensors_follow_the_new_firmware():
    r = _runner("asv", SIM_GPS1_ENABLE=0, SIM_GYR1_RND=0.3)
    _run(r, 1.0)
    r.reboot()
    fw = r.firmware
    assert fw.params.get("AHRS_EKF_TYPE") == 3 and fw.params.wire("SIM_GPS1_ENABLE") == 0
    assert fw.ekf is None  # a new filter starts with the new firmware
    _run(r, 3.0)
    assert not fw.ekf_ready and fw.ekf.fix is not None and not fw.ekf.fix.has_fix
    assert fw.params.set("SIM_GPS1_ENABLE", 1).accepted  # the suite watches the new table
    _run(r, 1.0)
    assert fw.ekf_ready


def test_a_broken_filter_restarts_and_the_vehicle_flies_on(monkeypatch):
    r = _hovering_quad()
    fw = r.firmware

    def broken(frame, dt_s):
        raise np.linalg.LinAlgError("Singular matrix")

    monkeypatch.setattr(fw.ekf, "step", broken)
    before = fw.nav
    r.step()
    assert fw.ekf is None and fw.nav == before  # flies on the last state for that step
    assert any("EKF3 IMU0 restarted" in text for _, text in fw.outbox)
    _run(r, 0.5)
    assert fw.ekf is not None and fw.armed and -fw.sim_truth.down_m > 8.0
