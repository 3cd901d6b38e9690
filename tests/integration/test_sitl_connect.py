"""SITL process: connect, identify, ready-to-arm, arm/disarm, modes, commands (docs/reference/ardupilot.md
§5.3 scenarios 1-4), several clients, UDP links, clean exit on signals."""

from __future__ import annotations

import os
import signal
import socket
import time

from tests.integration import sitl_helpers as h

mavlink = h.mavlink


def _texts_until(conn, needle: str, timeout_s: float = 5.0) -> str:
    msg = h.wait_msg(conn, "STATUSTEXT", lambda m: needle in m.text, timeout_s=timeout_s, what=needle)
    return msg.text


def test_identify_asv_and_quad_with_sysid_override(processes):
    boat = h.start_sitl(processes, "asv", "--lockstep", sysid=7)
    quad = h.start_sitl(processes, "quad", "--lockstep", "--instance", "2")
    cb, cq = h.connect(boat.url), h.connect(quad.url)
    hb = cb.messages["HEARTBEAT"]
    assert (hb.type, hb.autopilot, hb.get_srcSystem(), hb.get_srcComponent()) == (
        mavlink.MAV_TYPE_SURFACE_BOAT,
        mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
        7,
        1,
    )
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert hb.custom_mode == h.ROVER["HOLD"] and hb.system_status == mavlink.MAV_STATE_STANDBY
    hq = cq.messages["HEARTBEAT"]
    # instance 2 -> system id 3 (docs/architecture.md); Copter boots in STABILIZE.
    assert (hq.type, hq.autopilot, hq.get_srcSystem(), hq.custom_mode) == (
        mavlink.MAV_TYPE_QUADROTOR,
        mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
        3,
        h.COPTER["STABILIZE"],
    )
    assert h.command(cb, mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == 0
    ver = h.wait_msg(cb, "AUTOPILOT_VERSION")
    need = (
        mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
        | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    )
    assert ver.capabilities & need == need
    assert h.command(cb, mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HOME_POSITION) == 0
    home = h.wait_msg(cb, "HOME_POSITION")
    assert abs(home.latitude * 1e-7 - 38.6936) < 1e-6 and abs(home.longitude * 1e-7 + 9.22) < 1e-6


def test_heartbeat_is_1hz_of_sim_time_at_speedup(processes):
    sitl = h.start_sitl(processes, "asv", "--speedup", "20")
    conn = h.connect(sitl.url)
    clock = h.SimClock()
    stamps = []
    last_t = None
    deadline = time.monotonic() + 10
    while len(stamps) < 6 and time.monotonic() < deadline:
        msg = conn.recv_match(blocking=True, timeout=0.5)
        if msg is None:
            continue
        clock.see(msg)
        if msg.get_type() == "SYSTEM_TIME":
            last_t = msg.time_boot_ms / 1000.0
        if msg.get_type() == "HEARTBEAT" and last_t is not None:
            stamps.append(clock.now_s)
    gaps = [b - a for a, b in zip(stamps, stamps[1:], strict=False)]
    assert len(gaps) >= 4
    # Streams are scheduled on sim time: one heartbeat per sim second (+- one 0.1 s SYSTEM_TIME stamp).
    assert all(abs(g - 1.0) <= 0.11 for g in gaps), gaps


def test_prearm_refusal_then_ready_arm_disarm_and_force(processes):
    sitl = h.start_sitl(processes, "asv", "--lockstep")
    conn = h.connect(sitl.url)
    st = h.wait_msg(conn, "SYS_STATUS")
    assert not st.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK
    assert st.onboard_control_sensors_present & mavlink.MAV_SYS_STATUS_PREARM_CHECK
    assert h.arm(conn) == mavlink.MAV_RESULT_FAILED
    assert "PreArm: EKF not ready" in _texts_until(conn, "PreArm")
    ready = h.wait_ready_to_arm(conn, lockstep=True)
    assert ready.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_AHRS
    assert h.arm(conn) == mavlink.MAV_RESULT_ACCEPTED
    hb = h.tick_until(
        conn, "HEARTBEAT", lambda m: m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED, max_frames=15
    )
    assert hb.system_status == mavlink.MAV_STATE_STANDBY  # HOLD (Rover), armed
    assert h.disarm(conn) == mavlink.MAV_RESULT_ACCEPTED
    h.tick_until(
        conn, "HEARTBEAT", lambda m: not m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED, max_frames=15
    )
    # RTL is not armable; 21196 forces it anyway.
    assert h.set_mode(conn, h.ROVER["RTL"]) == mavlink.MAV_RESULT_ACCEPTED
    assert h.arm(conn) == mavlink.MAV_RESULT_FAILED
    assert "Mode not armable" in _texts_until(conn, "PreArm")
    assert h.arm(conn, force=True) == mavlink.MAV_RESULT_ACCEPTED


def test_modes_commands_and_exactly_one_ack(processes):
    sitl = h.start_sitl(processes, "quad", "--lockstep")
    conn = h.connect(sitl.url)
    # Before the EKF is up, position modes are refused.
    assert h.set_mode(conn, h.COPTER["GUIDED"]) == mavlink.MAV_RESULT_FAILED
    for _ in range(21):
        h.tick(conn)
    for name in ("GUIDED", "LOITER", "ALT_HOLD", "GUIDED"):
        assert h.set_mode(conn, h.COPTER[name]) == mavlink.MAV_RESULT_ACCEPTED
        h.tick_until(conn, "HEARTBEAT", lambda m, n=name: m.custom_mode == h.COPTER[n], max_frames=15)
    conn.mav.set_mode_send(conn.target_system, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, h.COPTER["LOITER"])
    ack = h.wait_msg(conn, "COMMAND_ACK", lambda m: m.command == mavlink.MAVLINK_MSG_ID_SET_MODE)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    h.tick_until(conn, "HEARTBEAT", lambda m: m.custom_mode == h.COPTER["LOITER"], max_frames=15)
    assert h.set_mode(conn, h.NO_SUCH_MODE) == mavlink.MAV_RESULT_FAILED
    assert h.set_mode(conn, h.COPTER["AUTO"]) == mavlink.MAV_RESULT_FAILED  # no mission
    # Takeoff needs GUIDED and armed.
    assert h.command(conn, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10) == mavlink.MAV_RESULT_FAILED
    assert h.command(conn, mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, 3.0) == mavlink.MAV_RESULT_ACCEPTED
    assert h.command(conn, mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, -5.0) == mavlink.MAV_RESULT_DENIED
    # Anything else: UNSUPPORTED, one ACK each, COMMAND_INT too.
    for cmd in (mavlink.MAV_CMD_DO_SET_SERVO, mavlink.MAV_CMD_PREFLIGHT_CALIBRATION):
        assert h.command(conn, cmd, 1, 2, 3) == mavlink.MAV_RESULT_UNSUPPORTED
    conn.mav.command_int_send(
        conn.target_system,
        1,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        mavlink.MAV_CMD_DO_SET_MODE,
        0,
        0,
        1,
        h.COPTER["GUIDED"],
        0,
        0,
        0,
        0,
        0,
    )
    for _ in range(5):
        h.tick(conn)
    acks = []
    conn.mav.command_long_send(conn.target_system, 1, mavlink.MAV_CMD_DO_SET_SERVO, 0, 0, 0, 0, 0, 0, 0, 0)
    for _ in range(20):
        h.setpoint_local(conn, h.MASK_TICK)
        while True:
            msg = h.wait_msg(conn, ["COMMAND_ACK", "LOCAL_POSITION_NED"])
            if msg.get_type() == "LOCAL_POSITION_NED":
                break
            acks.append(msg.command)
    assert acks.count(mavlink.MAV_CMD_DO_SET_SERVO) == 1
    h.tick_until(conn, "HEARTBEAT", lambda m: m.custom_mode == h.COPTER["GUIDED"], max_frames=15)


def test_several_tcp_clients_and_udp_link_both_ways(processes):
    udp_port = h.free_port(socket.SOCK_DGRAM)
    sitl = h.start_sitl(processes, "asv", "--lockstep", udp_out=[udp_port])
    a, b = h.connect(sitl.url, source_system=250), h.connect(sitl.url, source_system=251)
    gcs = h.connect(f"udpin:127.0.0.1:{udp_port}")
    # A command on one TCP client is answered on that client only.
    a.mav.command_long_send(1, 1, mavlink.MAV_CMD_DO_SET_SERVO, 0, 0, 0, 0, 0, 0, 0, 0)
    ack = h.wait_msg(a, "COMMAND_ACK")
    assert ack.target_system == 250 and ack.result == mavlink.MAV_RESULT_UNSUPPORTED
    # The UDP link takes packets sent back to it (as ArduPilot with MAVProxy's udpin).
    assert h.set_mode(gcs, h.ROVER["MANUAL"]) == mavlink.MAV_RESULT_ACCEPTED
    h.tick_until(gcs, "HEARTBEAT", lambda m: m.custom_mode == h.ROVER["MANUAL"], max_frames=15)
    for conn in (a, b):
        h.wait_msg(conn, "HEARTBEAT", lambda m: m.custom_mode == h.ROVER["MANUAL"])


def test_sigterm_and_sigint_exit_cleanly(processes):
    for sig in (signal.SIGTERM, signal.SIGINT):
        sitl = h.start_sitl(processes, "quad", "--speedup", "5")
        h.connect(sitl.url)
        os.kill(sitl.proc.pid, sig)
        rc = sitl.proc.wait(timeout=10)
        assert rc == 0
        assert b"stopped" in sitl.proc.stdout.read()
