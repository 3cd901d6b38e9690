"""Stream-rate control (SET_MESSAGE_INTERVAL, REQUEST_DATA_STREAM, REQUEST_MESSAGE, SRn_ params),
TIMESYNC and the parameter protocol, in lockstep so every count is exact (frames of 0.1 s)."""

from __future__ import annotations

import math

from tests.integration import sitl_helpers as h

mavlink = h.mavlink


def _count(conn, mtype: str, frames: int, settle: int = 5) -> tuple[int, int]:
    """(messages of ``mtype``, LOCAL_POSITION_NEDs) over ``frames`` lockstep frames, after
    ``settle`` frames (a new rate starts with one message at once)."""
    for _ in range(settle):
        h.frame_messages(conn)
    n = lpn = 0
    for _ in range(frames):
        for msg in h.frame_messages(conn):
            n += msg.get_type() == mtype
            lpn += msg.get_type() == "LOCAL_POSITION_NED"
    return n, lpn


def _interval(conn, msg_id: int, interval_us: float) -> int:
    return h.command(conn, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, interval_us)


def test_stream_rate_control(processes):
    sitl = h.start_sitl(processes, "asv", "--lockstep")
    conn = h.connect(sitl.url)
    _count(conn, "ATTITUDE", 25)  # past the EKF start (which announces HOME_POSITION once)
    att = mavlink.MAVLINK_MSG_ID_ATTITUDE
    assert _count(conn, "ATTITUDE", 20) == (20, 20)  # default EXTRA1 10 Hz
    assert _interval(conn, att, 500_000) == mavlink.MAV_RESULT_ACCEPTED
    assert _count(conn, "ATTITUDE", 20) == (4, 20)  # 2 Hz over 2 s
    assert _interval(conn, att, -1) == mavlink.MAV_RESULT_ACCEPTED
    assert _count(conn, "ATTITUDE", 20) == (0, 20)
    assert _interval(conn, att, 0) == mavlink.MAV_RESULT_ACCEPTED  # default again
    assert _count(conn, "ATTITUDE", 20) == (20, 20)
    assert _interval(conn, 99_999, 100_000) == mavlink.MAV_RESULT_DENIED
    # GET_MESSAGE_INTERVAL reports the current rate.
    assert h.command(conn, mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, att) == mavlink.MAV_RESULT_ACCEPTED
    assert h.wait_msg(conn, "MESSAGE_INTERVAL").interval_us == 100_000
    # REQUEST_DATA_STREAM as MAVProxy sends it (per group, Hz).
    conn.mav.request_data_stream_send(conn.target_system, 1, mavlink.MAV_DATA_STREAM_EXTRA1, 1, 1)
    assert _count(conn, "ATTITUDE", 20) == (2, 20)
    conn.mav.request_data_stream_send(conn.target_system, 1, mavlink.MAV_DATA_STREAM_ALL, 0, 0)
    assert _count(conn, "GLOBAL_POSITION_INT", 20) == (0, 20)
    # Even with LOCAL_POSITION_NED stopped, each lockstep frame still ends with exactly one.
    assert _interval(conn, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, -1) == mavlink.MAV_RESULT_ACCEPTED
    assert _count(conn, "LOCAL_POSITION_NED", 10) == (10, 10)
    # SR0_ parameters set the TCP link's group rates and take effect at once.
    conn.mav.param_set_send(conn.target_system, 1, b"SR0_EXTRA1", 5, mavlink.MAV_PARAM_TYPE_INT32)
    assert h.wait_msg(conn, "PARAM_VALUE", lambda m: m.param_id == "SR0_EXTRA1").param_value == 5
    assert _count(conn, "ATTITUDE", 20) == (10, 20)
    # REQUEST_MESSAGE answers once.
    assert h.command(conn, mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HOME_POSITION) == 0
    h.wait_msg(conn, "HOME_POSITION")
    assert _count(conn, "HOME_POSITION", 30)[0] == 0


def test_timesync_answered_with_sim_time(processes):
    sitl = h.start_sitl(processes, "quad", "--lockstep")
    conn = h.connect(sitl.url)
    for _ in range(12):
        lpn = h.tick(conn)
    conn.mav.timesync_send(0, 123456789)
    reply = h.wait_msg(conn, "TIMESYNC", lambda m: m.tc1 != 0)
    assert reply.ts1 == 123456789
    assert reply.tc1 == lpn.time_boot_ms * 1_000_000  # nanoseconds of sim time


def _read_all_params(conn) -> dict[str, float]:
    conn.mav.param_request_list_send(conn.target_system, 1)
    first = h.wait_msg(conn, "PARAM_VALUE")
    seen = {first.param_index: (first.param_id, first.param_value)}
    while len(seen) < first.param_count:
        m = h.wait_msg(conn, "PARAM_VALUE", timeout_s=5)
        assert m.param_count == first.param_count
        seen[m.param_index] = (m.param_id, m.param_value)
    assert sorted(seen) == list(range(first.param_count))
    return dict(seen.values())


def _set(conn, name: str, value: float) -> float:
    conn.mav.param_set_send(conn.target_system, 1, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32)
    # PARAM_VALUE carries a float32: compare with that precision.
    return h.wait_msg(conn, "PARAM_VALUE", lambda m: m.param_id == name, what=name).param_value


def test_parameter_round_trip_and_refusals(processes):
    sitl = h.start_sitl(processes, "asv", "--lockstep")
    conn = h.connect(sitl.url)
    params = _read_all_params(conn)
    assert params["GUID_TIMEOUT"] == 3.0 and params["SR0_POSITION"] == 10
    assert {"WP_SPEED", "LOIT_RADIUS", "CS_HDG_P", "CS_SPD_I", "SR1_EXT_STAT"} <= set(params)
    assert _set(conn, "GUID_TIMEOUT", 1.5) == 1.5
    conn.mav.param_request_read_send(conn.target_system, 1, b"GUID_TIMEOUT", -1)
    by_name = h.wait_msg(conn, "PARAM_VALUE", lambda m: m.param_id == "GUID_TIMEOUT")
    assert by_name.param_value == 1.5
    assert by_name.param_index == 65535  # ArduPilot answers a read by name with index -1
    index = list(params).index("GUID_TIMEOUT")  # the list came in index order over TCP
    conn.mav.param_request_read_send(conn.target_system, 1, b"", index)
    by_index = h.wait_msg(conn, "PARAM_VALUE")
    assert (by_index.param_id, by_index.param_index) == ("GUID_TIMEOUT", index)
    # NaN is refused (PARAM_ERROR, as ArduPilot; here also a STATUSTEXT and the old value echoed).
    assert _set(conn, "GUID_TIMEOUT", math.nan) == 1.5
    assert "not finite" in h.wait_msg(conn, "STATUSTEXT", lambda m: "Param refused" in m.text).text
    # Out of range: stored at the bound, and said so (docs/sitl.md, "Parameters"; ArduPilot stores it
    # as given).
    assert _set(conn, "GUID_TIMEOUT", 99.0) == 5.0  # range 0.1..5 s (ArduPilot's)
    said = h.wait_msg(conn, "STATUSTEXT", lambda m: "GUID_TIMEOUT" in m.text).text
    assert "outside 0.1..5, set to 5" in said
    assert _set(conn, "CS_HDG_P", -1.0) == 0.0  # a gain is >= 0
    assert _set(conn, "CS_SPD_MIN", -1000.0) == -1000.0  # accepted: -1000 < CS_SPD_MAX
    assert _set(conn, "CS_SPD_MIN", 1000.0) == 0.0  # the range's top (CS_SPD_MIN <= 0)
    assert _set(conn, "SR0_EXTRA1", 2.5) == 2  # an INT16: truncated as AP_Param::set_float does


def test_parameters_take_effect(processes):
    sitl = h.start_sitl(processes, "asv", "--lockstep")
    conn = h.connect(sitl.url)
    assert _set(conn, "GUID_TIMEOUT", 1.0) == 1.0
    assert abs(_set(conn, "CS_VMAX", 0.3) - 0.3) < 1e-6  # the speed loop's reference clip
    h.wait_ready_to_arm(conn, lockstep=True)
    assert h.set_mode(conn, h.ROVER["GUIDED"]) == 0 and h.arm(conn) == 0
    for _ in range(200):
        msgs = h.frame_messages(conn, lambda: h.setpoint_local(conn, h.MASK_VELOCITY, vel=(0.8, 0.0, 0.0)))
    lpn = msgs[-1]
    assert abs(math.hypot(lpn.vx, lpn.vy) - 0.3) < 0.03
    texts = []
    for _ in range(15):  # 1.5 s: the 1 s timeout has fired
        texts += [m.text for m in h.frame_messages(conn) if m.get_type() == "STATUSTEXT"]
    assert any("last 1 secs, loitering" in t for t in texts), texts


def test_message_intervals_a_get_could_not_report_are_denied(processes):
    """SET_MESSAGE_INTERVAL outside what MESSAGE_INTERVAL.interval_us (int32) holds, or faster than
    1 kHz, is DENIED and changes nothing; GET_MESSAGE_INTERVAL always answers in range."""
    sitl = h.start_sitl(processes, "asv", "--lockstep")
    conn = h.connect(sitl.url)
    att = mavlink.MAVLINK_MSG_ID_ATTITUDE

    def reported() -> int:
        assert h.command(conn, mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, att) == mavlink.MAV_RESULT_ACCEPTED
        return h.wait_msg(conn, "MESSAGE_INTERVAL", lambda m: m.message_id == att).interval_us

    for bad in (math.nan, math.inf, -math.inf, 1e30, 2.0**31, -2.0, 500.0):
        assert _interval(conn, att, bad) == mavlink.MAV_RESULT_DENIED, bad
        assert reported() == 100_000, bad  # the default 10 Hz, untouched
    assert _interval(conn, att + 0.5, 100_000) == mavlink.MAV_RESULT_DENIED  # ids are whole numbers
    longest = 2**31 - 128  # the largest float32 (COMMAND_LONG's params) not above int32's maximum
    assert _interval(conn, att, longest) == mavlink.MAV_RESULT_ACCEPTED
    assert reported() == longest
    assert _interval(conn, att, 1000) == mavlink.MAV_RESULT_ACCEPTED
    assert reported() == 1000
    assert sitl.proc.poll() is None
