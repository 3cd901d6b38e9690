"""The mission protocol of a real SITL process over TCP, driven by pymavlink: the cases a ground
station runs into, QGroundControl's connect sequence, and missions kept across a restart.

Every reply is awaited with a wall bound; the protocol's own timers (1 s resend, 8 s give-up,
ArduPilot's MissionItemProtocol.h) run on the vehicle's wall clock, so the abandoned-upload test
waits for them (about 9 s). The results compared are ArduPilot's MAV_MISSION_RESULTs for the same
case (docs/reference/ardupilot.md §8.1).
"""

from __future__ import annotations

import json

from tests.integration import mission_client as mc
from tests.integration import sitl_helpers as h

mavlink = h.mavlink
PARAM_REPLY_S = 5.0  # QGC's ParameterManager waits this long for the list to start
QGC_ACK_TIMEOUT_S = 1.5  # QGC PlanManager::_ackTimeoutMilliseconds; QGC retries 5 times after it
QGC_MAX_RETRIES = 5


def _mission(n: int) -> list[dict]:
    """Home slot, then n waypoints 10 m apart going north."""
    return [mc.item(0)] + [mc.item(i, north=10.0 * i) for i in range(1, n + 1)]


def test_downloads_in_any_order_too_many_items_and_unknown_types_are_answered(processes):
    sitl = h.start_sitl(processes, "asv")
    conn = h.connect(sitl.url)
    assert mc.upload(conn, _mission(3)) == mavlink.MAV_MISSION_ACCEPTED
    # Out-of-order MISSION_REQUEST_INT: each answered with its own item.
    conn.mav.mission_request_list_send(1, 1, mc.MISSION)
    assert mc.wait(conn, "MISSION_COUNT").count == 4
    for seq in (3, 1, 2, 0, 2):
        conn.mav.mission_request_int_send(1, 1, seq, mc.MISSION)
        got = mc.wait(conn, "MISSION_ITEM_INT")
        assert got.seq == seq and (seq == 0 or got.x == mc.latlon_e7(10.0 * seq, 0.0)[0]), got
    conn.mav.mission_request_int_send(1, 1, 9, mc.MISSION)  # beyond: the real count, then ERROR
    assert mc.wait(conn, "MISSION_COUNT").count == 4
    assert mc.wait(conn, "MISSION_ACK").type == mavlink.MAV_MISSION_ERROR
    # Too many items.
    conn.mav.mission_count_send(1, 1, 701, mc.MISSION)
    assert mc.wait(conn, "MISSION_ACK").type == mavlink.MAV_MISSION_NO_SPACE
    assert mc.wait(conn, "STATUSTEXT", cond=lambda m: "items are supported" in m.text).text == (
        "Only 700 items are supported"
    )
    # Wrong mission types.
    conn.mav.mission_count_send(1, 1, 2, 3)
    ack = mc.wait(conn, "MISSION_ACK")
    assert (ack.type, ack.mission_type) == (mavlink.MAV_MISSION_UNSUPPORTED, 3)
    conn.mav.mission_request_list_send(1, 1, 7)
    assert mc.wait(conn, "MISSION_ACK").type == mavlink.MAV_MISSION_UNSUPPORTED
    # A bad item ends its upload with its reason; the stored mission is untouched.
    bad = _mission(2)
    bad[2] = mc.item(2, north=20.0, frame=mavlink.MAV_FRAME_LOCAL_NED)
    assert mc.upload(conn, bad) == mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    assert [m.x for m in mc.download(conn)[1:]] == [mc.latlon_e7(10.0 * i, 0.0)[0] for i in (1, 2, 3)]


def test_an_abandoned_upload_is_retried_then_cancelled_and_uploads_and_downloads_wait_for_it(processes):
    sitl = h.start_sitl(processes, "asv")
    conn = h.connect(sitl.url)
    other = h.connect(sitl.url, source_system=254)
    assert mc.upload(conn, _mission(2)) == mavlink.MAV_MISSION_ACCEPTED
    conn.mav.mission_count_send(1, 1, 4, mc.MISSION)
    assert mc.wait(conn, "MISSION_REQUEST_INT").seq == 0
    mc.send_item(conn, mc.item(0))
    assert mc.wait(conn, "MISSION_REQUEST_INT").seq == 1
    mc.send_item(conn, mc.item(1, north=50.0))  # ... and then nothing more: abandoned half way
    # Meanwhile another ground station may neither upload nor download this mission.
    other.mav.mission_count_send(1, 1, 2, mc.MISSION)
    assert mc.wait(other, "MISSION_ACK").type == mavlink.MAV_MISSION_DENIED
    other.mav.mission_request_list_send(1, 1, mc.MISSION)  # a download during an upload
    assert mc.wait(other, "MISSION_ACK").type == mavlink.MAV_MISSION_DENIED
    # The vehicle asks for item 2 again after 1 s, and gives up 8 s after the last item.
    assert mc.wait(conn, "MISSION_REQUEST_INT", timeout_s=3.0, cond=lambda m: m.seq == 2) is not None
    cancelled = mc.wait(conn, "MISSION_ACK", timeout_s=12.0)
    assert cancelled.type == mavlink.MAV_MISSION_OPERATION_CANCELLED
    # The old mission stands (an upload replaces it only when complete), and a new upload goes through.
    assert len(mc.download(other)) == 3
    assert mc.upload(other, _mission(1)) == mavlink.MAV_MISSION_ACCEPTED
    assert len(mc.download(conn)) == 2
    # An upload abandoned half way and restarted by the same ground station.
    conn.mav.mission_count_send(1, 1, 5, mc.MISSION)
    mc.wait(conn, "MISSION_REQUEST_INT")
    assert mc.upload(conn, _mission(3)) == mavlink.MAV_MISSION_ACCEPTED
    assert len(mc.download(conn)) == 4


def test_mission_item_float_is_taken_with_a_warning_and_fence_and_rally_round_trip(processes):
    sitl = h.start_sitl(processes, "asv")
    conn = h.connect(sitl.url)
    conn.mav.mission_count_send(1, 1, 2, mc.MISSION)
    for seq, north in ((0, 0.0), (1, 30.0)):
        req = mc.wait(conn, ["MISSION_REQUEST_INT", "MISSION_REQUEST"])
        assert req.seq == seq
        lat, lon = mc.latlon_e7(north, 0.0)
        conn.mav.mission_item_send(
            1,
            1,
            seq,
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
            mavlink.MAV_CMD_NAV_WAYPOINT,
            0,
            1,
            0,
            0,
            0,
            0,
            lat * 1e-7,
            lon * 1e-7,
            5.0,
            mc.MISSION,
        )
    texts = []
    reply = mc.wait(conn, ["MISSION_ACK", "STATUSTEXT"])
    while reply is not None and reply.get_type() == "STATUSTEXT":
        texts.append(reply.text)
        reply = mc.wait(conn, ["MISSION_ACK", "STATUSTEXT"])
    assert reply is not None and reply.type == mavlink.MAV_MISSION_ACCEPTED
    assert texts.count("got MISSION_ITEM; GCS should send MISSION_ITEM_INT") == 1, texts  # once per upload
    # MISSION_ITEM carries float32 degrees: at 38.7 deg one step is 2^-18 deg = 38e-7 deg (~0.4 m), so the
    # stored latitude is within half a step of the one meant (why ArduPilot asks for MISSION_ITEM_INT).
    assert abs(mc.download(conn)[1].x - mc.latlon_e7(30.0, 0.0)[0]) <= 19
    vertex = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
    fence = [
        mc.item(
            i,
            vertex,
            north=20.0 * (i == 1),
            east=20.0 * (i == 2) + 1.0,
            frame=mavlink.MAV_FRAME_GLOBAL,
            params=(3, 0, 0, 0),
            mission_type=mc.FENCE,
        )
        for i in range(3)
    ]
    assert mc.upload(conn, fence, mc.FENCE) == mavlink.MAV_MISSION_ACCEPTED
    rally = [
        mc.item(
            0,
            mavlink.MAV_CMD_NAV_RALLY_POINT,
            north=5.0,
            z=20.0,
            frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
            params=(0, 0, 0, 0),
            mission_type=mc.RALLY,
        )
    ]
    assert mc.upload(conn, rally, mc.RALLY) == mavlink.MAV_MISSION_ACCEPTED
    assert [(m.x, m.y) for m in mc.download(conn, mc.FENCE)] == [(f["x"], f["y"]) for f in fence]
    (r,) = mc.download(conn, mc.RALLY)
    assert (r.command, r.z, r.x) == (mavlink.MAV_CMD_NAV_RALLY_POINT, 20.0, rally[0]["x"])


def _qgc_wait(conn, types, cond=None):
    """QGC's way: wait QGC_ACK_TIMEOUT_S for the reply (None: QGC would time out and retry)."""
    return mc.wait(conn, types, QGC_ACK_TIMEOUT_S, cond)


def test_the_qgroundcontrol_connect_sequence_completes_without_a_time_out(processes):
    """QGC's InitialConnectStateMachine: AUTOPILOT_VERSION, the parameters, then the mission, fence
    and rally point downloads (PlanManager: MISSION_REQUEST_LIST, MISSION_REQUEST_INT per item, a
    MISSION_ACK), each reply within QGC's 1.5 s ack time-out, so QGC never has to retry."""
    sitl = h.start_sitl(processes, "quad")
    loader = h.connect(sitl.url, source_system=250)
    assert mc.upload(loader, _mission(4)) == mavlink.MAV_MISSION_ACCEPTED
    fence = [
        mc.item(
            0,
            mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
            north=1.0,
            frame=mavlink.MAV_FRAME_GLOBAL,
            params=(50, 0, 0, 0),
            mission_type=mc.FENCE,
        )
    ]
    assert mc.upload(loader, fence, mc.FENCE) == mavlink.MAV_MISSION_ACCEPTED
    loader.close()

    qgc = h.connect(sitl.url, source_system=255)  # QGC: system 255, component 190 (MISSIONPLANNER)
    qgc.mav.heartbeat_send(
        mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE
    )
    qgc.mav.command_long_send(
        1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0
    )
    version = _qgc_wait(qgc, "AUTOPILOT_VERSION")
    caps = mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    caps |= mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
    assert version is not None and version.capabilities & caps == caps
    assert not version.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT  # MISSION_INT only

    qgc.mav.param_request_list_send(1, 1)
    first = mc.wait(qgc, "PARAM_VALUE", PARAM_REPLY_S)
    assert first is not None
    seen = {first.param_index}
    while len(seen) < first.param_count:
        msg = _qgc_wait(qgc, "PARAM_VALUE")
        assert msg is not None, f"parameters stopped at {len(seen)} of {first.param_count}"
        seen.add(msg.param_index)

    counts = {}
    for mtype in (mc.MISSION, mc.FENCE, mc.RALLY):  # QGC asks for fence and rally when capable
        retries = 0
        qgc.mav.mission_request_list_send(1, 1, mtype)
        count = _qgc_wait(qgc, "MISSION_COUNT", lambda m, t=mtype: m.mission_type == t)
        while count is None and retries < QGC_MAX_RETRIES:
            retries += 1
            qgc.mav.mission_request_list_send(1, 1, mtype)
            count = _qgc_wait(qgc, "MISSION_COUNT", lambda m, t=mtype: m.mission_type == t)
        assert count is not None and retries == 0, (mtype, retries)
        for seq in range(count.count):
            qgc.mav.mission_request_int_send(1, 1, seq, mtype)
            got = _qgc_wait(
                qgc, "MISSION_ITEM_INT", lambda m, s=seq, t=mtype: m.seq == s and m.mission_type == t
            )
            assert got is not None, (mtype, seq)
        qgc.mav.mission_ack_send(1, 1, mavlink.MAV_MISSION_ACCEPTED, mtype)
        counts[mtype] = count.count
    assert counts == {mc.MISSION: 5, mc.FENCE: 1, mc.RALLY: 0}


def test_the_mission_is_kept_across_a_restart_and_wipe_clears_it(processes, tmp_path):
    state = tmp_path / "state"
    sitl = h.start_sitl(processes, "asv", "--state-dir", str(state))
    conn = h.connect(sitl.url)
    assert mc.upload(conn, _mission(3)) == mavlink.MAV_MISSION_ACCEPTED
    conn.close()
    assert processes.stop(sitl.proc) == 0
    saved = json.loads((state / f"vehicle-{sitl.sysid}.json").read_text())
    assert len(saved["sections"]["mission"]["items"]) == 4

    again = h.start_sitl(processes, "asv", "--state-dir", str(state))
    conn = h.connect(again.url)
    got = mc.download(conn)
    assert [(m.seq, m.command) for m in got] == [(i, mavlink.MAV_CMD_NAV_WAYPOINT) for i in range(4)]
    assert [m.x for m in got[1:]] == [mc.latlon_e7(10.0 * i, 0.0)[0] for i in (1, 2, 3)]
    current = mc.wait(conn, "MISSION_CURRENT")
    assert (current.total, current.mission_state) == (3, mavlink.MISSION_STATE_NOT_STARTED)
    conn.close()
    processes.stop(again.proc)

    wiped = h.start_sitl(processes, "asv", "--state-dir", str(state), "--wipe")
    conn = h.connect(wiped.url)
    assert mc.download(conn) == []
    assert mc.wait(conn, "MISSION_CURRENT").mission_state == mavlink.MISSION_STATE_NO_MISSION
