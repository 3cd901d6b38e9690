"""What an ArduPilot ground station reads from a real SITL process (docs/sitl.md): the sensor,
estimator, power and RC messages in their SRn_ groups, SYS_STATUS's GEOFENCE and RC_RECEIVER bits,
the parameter protocol's answers (PARAM_ERROR, a range's bound), and MAVLink routing between two
clients as ArduPilot's MAVLink_routing does it, and MAVLink FTP's immediate NACKs. Lockstep; budget
~6 s wall."""

from __future__ import annotations

import math
import struct

from tests.integration import sitl_helpers as h

mavlink = h.mavlink
# MAVLink FTP opcodes and NACK codes (GCS_FTP.h; docs/reference/ardupilot.md §13).
FTP_LIST_DIRECTORY, FTP_OPEN_RO, FTP_CREATE_FILE, FTP_ACK, FTP_NACK = 3, 4, 6, 128, 129
FTP_FAIL, FTP_FILE_NOT_FOUND = 1, 10
GEOFENCE = mavlink.MAV_SYS_STATUS_GEOFENCE
RC = mavlink.MAV_SYS_STATUS_SENSOR_RC_RECEIVER


def _frames(conn, n: int, send=None) -> list:
    out: list = []
    for _ in range(n):
        out += h.frame_messages(conn, send)
    return out


def _last(msgs: list, name: str):
    found = [m for m in msgs if m.get_type() == name]
    assert found, f"no {name} in {sorted({m.get_type() for m in msgs})}"
    return found[-1]


def test_sensor_estimator_power_and_rc_messages_and_the_health_bits(processes):
    sitl = h.start_sitl(processes, "quad", "--lockstep")
    conn = h.connect(sitl.url)
    h.wait_ready_to_arm(conn, lockstep=True)
    msgs = _frames(conn, 12)  # 1.2 s: every default group at least once (EXTRA3 and RAW_SENS are 1 Hz)
    imu = _last(msgs, "RAW_IMU")
    # At rest and level: the specific force is 1 g up, -1000 mG on the body's z (ArduPilot's sign).
    assert (abs(imu.xacc), abs(imu.yacc), imu.zacc) == (0, 0, -1000)
    assert _last(msgs, "SCALED_IMU").zacc == -1000
    baro = _last(msgs, "SCALED_PRESSURE")
    home_alt = _last(msgs, "GLOBAL_POSITION_INT").alt / 1000.0
    # ISA at the home's altitude: 1013.25 hPa at sea level, -0.12 hPa per metre near it.
    assert abs(baro.press_abs - 1013.25 * (1 - 2.25577e-5 * home_alt) ** 5.25588) < 1e-3
    ekf = _last(msgs, "EKF_STATUS_REPORT")
    assert ekf.flags == 831  # attitude, velocities, positions and predicted positions: what SITL shows
    assert _last(msgs, "POWER_STATUS").Vcc == 5000 and _last(msgs, "MEMINFO").freemem32 > 0
    vib = _last(msgs, "VIBRATION")
    assert (vib.vibration_z, vib.clipping_0) == (0.0, 0)
    ahrs2 = _last(msgs, "AHRS2")
    gpi = _last(msgs, "GLOBAL_POSITION_INT")
    assert (ahrs2.lat, ahrs2.lng) == (gpi.lat, gpi.lon)
    rc = _last(msgs, "RC_CHANNELS")
    assert (rc.chancount, rc.chan3_raw, rc.rssi) == (0, 0, 255)  # no RC input yet
    present, enabled, health = (_last(msgs, "SYS_STATUS").onboard_control_sensors_present,
                                _last(msgs, "SYS_STATUS").onboard_control_sensors_enabled,
                                _last(msgs, "SYS_STATUS").onboard_control_sensors_health)
    # A circle and a max-altitude fence are configured by default (FENCE_TYPE 7) but FENCE_ENABLE is 0:
    # present, not enabled, healthy, so MAVProxy says "fence present" and never "fence breach".
    assert present & GEOFENCE and not enabled & GEOFENCE and health & GEOFENCE
    assert not present & RC
    conn.mav.rc_channels_override_send(sitl.sysid, 1, 1500, 1500, 1500, 1500, *([0xFFFF] * 4), *([0] * 10))
    msgs = _frames(conn, 6)
    rc = _last(msgs, "RC_CHANNELS")
    assert (rc.chancount, rc.chan3_raw) == (4, 1500)
    status = _last(msgs, "SYS_STATUS")
    assert status.onboard_control_sensors_present & RC and status.onboard_control_sensors_health & RC
    # REQUEST_DATA_STREAM RAW_SENSORS at 0 stops the RAW_SENS group on this link only.
    conn.mav.request_data_stream_send(sitl.sysid, 1, mavlink.MAV_DATA_STREAM_RAW_SENSORS, 0, 0)
    msgs = _frames(conn, 12)
    assert not [m for m in msgs if m.get_type() in ("RAW_IMU", "SCALED_PRESSURE")]


def test_parameter_protocol_answers_as_ardupilot(processes):
    sitl = h.start_sitl(processes, "quad", "--lockstep")
    conn = h.connect(sitl.url)
    target = sitl.sysid
    conn.mav.param_set_send(target, 1, b"NO_SUCH_PARAM", 1.0, mavlink.MAV_PARAM_TYPE_REAL32)
    err = h.wait_msg(conn, "PARAM_ERROR")  # ArduPilot (Oct 2025 on): DOES_NOT_EXIST, no PARAM_VALUE
    assert (err.param_id, err.error) == ("NO_SUCH_PARAM", mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST)
    conn.mav.param_request_read_send(target, 1, b"NO_SUCH_PARAM", -1)
    assert h.wait_msg(conn, "PARAM_ERROR").error == mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST
    conn.mav.param_set_send(target, 1, b"RTL_ALT", math.nan, mavlink.MAV_PARAM_TYPE_INT32)
    assert h.wait_msg(conn, "PARAM_ERROR").error == mavlink.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
    echo = h.wait_msg(conn, "PARAM_VALUE", lambda m: m.param_id == "RTL_ALT")
    assert (echo.param_value, echo.param_type, echo.param_index) == (
        1500, mavlink.MAV_PARAM_TYPE_INT32, 65535)
    conn.mav.param_set_send(target, 1, b"RTL_ALT", 1e9, mavlink.MAV_PARAM_TYPE_INT32)
    # Beyond @Range (30..300000 cm): stored at the bound and said so (ArduPilot would keep 1e9).
    assert h.wait_msg(conn, "PARAM_VALUE", lambda m: m.param_id == "RTL_ALT").param_value == 300_000
    assert "outside 30..300000" in h.wait_msg(conn, "STATUSTEXT", lambda m: "RTL_ALT" in m.text).text
    conn.mav.param_set_send(target, 1, b"ANGLE_MAX", 3000.4, mavlink.MAV_PARAM_TYPE_INT16)
    assert h.wait_msg(conn, "PARAM_VALUE", lambda m: m.param_id == "ANGLE_MAX").param_value == 3000


def _from(conn, mtype: str, sysid: int):
    """The first ``mtype`` from system ``sysid`` (any component), within 5 s."""
    for _ in range(100):
        m = conn.recv_match(type=mtype, blocking=True, timeout=0.05)
        if m is not None and m.get_srcSystem() == sysid:
            return m
    raise AssertionError(f"no {mtype} from system {sysid}")


def test_heartbeats_and_targeted_messages_are_routed_between_links(processes):
    sitl = h.start_sitl(processes, "asv", "--lockstep")
    gcs = h.connect(sitl.url, source_system=255)
    other = h.connect(sitl.url, source_system=201)
    gcs.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    h.frame_messages(gcs)  # handled: the GCS link is active (a heartbeat goes only to active links)
    other.mav.heartbeat_send(mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    seen = _from(gcs, "HEARTBEAT", 201)
    assert seen.type == mavlink.MAV_TYPE_ONBOARD_CONTROLLER  # forwarded as it came
    gcs.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    assert _from(other, "HEARTBEAT", 255).type == mavlink.MAV_TYPE_GCS
    # A command for system 201 goes to the link 201 was heard on, and is not the vehicle's to answer.
    gcs.mav.command_long_send(201, 190, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 0, 0, 0, 0, 0, 0)
    cmd = _from(other, "COMMAND_LONG", 255)
    assert (cmd.target_system, cmd.command) == (201, mavlink.MAV_CMD_DO_SET_MODE)
    acks = [m for m in h.frame_messages(gcs) if m.get_type() == "COMMAND_ACK"]
    assert not acks


def _ftp(conn, seq: int, opcode: int, data: bytes = b"", session: int = 0, offset: int = 0):
    """Send one MAVLink FTP request (GCS_FTP's 12-byte header) and return the reply's
    (seq, opcode, req_opcode, data)."""
    payload = struct.pack("<HBBBBBBI", seq, session, opcode, len(data), 0, 0, 0, offset) + data
    conn.mav.file_transfer_protocol_send(0, conn.target_system, 1, payload.ljust(251, b"\0"))
    reply = bytes(h.wait_msg(conn, "FILE_TRANSFER_PROTOCOL", timeout_s=5.0).payload)
    r_seq, _, r_op, r_size, r_req = struct.unpack_from("<HBBBB", reply)
    return r_seq, r_op, r_req, reply[12:12 + r_size]


def test_ftp_answers_every_other_file_and_operation_at_once_with_a_nack(processes):
    """Only @PARAM/param.pck exists (MAVProxy's download of it: test_mavproxy_ardupilot.py); any other
    file, a directory listing or a write is NACKed in the reply to the request, so a ground station
    never waits out its FTP time-out (GCS_FTP's error codes, docs/reference/ardupilot.md §13)."""
    sitl = h.start_sitl(processes, "quad", "--lockstep")
    conn = h.connect(sitl.url)
    cases = [
        (FTP_OPEN_RO, b"@SYS/threads.txt", FTP_FILE_NOT_FOUND),
        (FTP_LIST_DIRECTORY, b"/", FTP_FILE_NOT_FOUND),
        (FTP_CREATE_FILE, b"/tmp/x", FTP_FAIL),
    ]
    for seq, (op, name, error) in enumerate(cases, start=1):
        r_seq, r_op, r_req, data = _ftp(conn, seq, op, name)
        assert (r_seq, r_op, r_req) == (seq + 1, FTP_NACK, op), (name, r_op)
        assert data[:1] == bytes([error]), (name, data)
    # The pack itself opens: the ACK's size is ArduPilot's estimate, 12 bytes a parameter.
    conn.mav.param_request_read_send(sitl.sysid, 1, b"", 0)
    count = h.wait_msg(conn, "PARAM_VALUE").param_count
    r_seq, r_op, r_req, data = _ftp(conn, 10, FTP_OPEN_RO, b"@PARAM/param.pck")
    assert (r_op, r_req) == (FTP_ACK, FTP_OPEN_RO) and struct.unpack("<I", data[:4])[0] == 12 * count
