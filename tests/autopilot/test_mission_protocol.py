"""The mission protocol state machine (autopilot.mission.protocol), without sockets or clocks.

Messages go in as method calls with a link token, a sender and a time; what comes out is compared
with what ArduPilot sends in the same case (docs/reference/ardupilot.md §8.1). Times are exact
arguments, so the time-out and resend assertions are on the protocol's own constants, not on a clock.
"""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mission.items import FENCE, MISSION, RALLY, MissionItem
from autopilot.mission.protocol import (
    RESEND_REQUEST_S,
    UPLOAD_TIMEOUT_S,
    MissionProtocol,
    Peer,
    Reply,
    Text,
)
from autopilot.mission.store import CAPACITY, MissionStore
from autopilot.storage import VehicleStore

GCS = Peer(255, 190)
OTHER = Peer(254, 1)
LINK = "tcp-1"
LAT, LON = 386936000, -92200000  # 1e-7 degrees, near the SITL's default home
C = mavlink


class Host:
    """The vehicle side, recording what the protocol asked."""

    def __init__(self) -> None:
        self.clearable = True
        self.guided: list[MissionItem] = []
        self.changed: list[int] = []
        self.current = 0
        self.set_to: list[int] = []

    def home_item(self) -> MissionItem:
        return MissionItem(0, C.MAV_FRAME_GLOBAL, C.MAV_CMD_NAV_WAYPOINT, x=LAT, y=LON, z=12.5)

    def current_nav_index(self) -> int:
        return self.current

    def mission_clearable(self) -> bool:
        return self.clearable

    def set_current(self, seq: int) -> bool:
        self.set_to.append(seq)
        return 0 < seq < 4

    def guided_request(self, item: MissionItem) -> bool:
        self.guided.append(item)
        return True

    def change_alt_request(self, item: MissionItem) -> None:
        self.guided.append(item)

    def mission_changed(self, mission_type: int) -> None:
        self.changed.append(mission_type)


def wp(seq: int, n: int = 0, **kw) -> MissionItem:
    fields = dict(
        frame=C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command=C.MAV_CMD_NAV_WAYPOINT, x=LAT + n, y=LON, z=10.0
    )
    fields.update(kw)
    return MissionItem(seq, **fields)


def make(tmp_path=None) -> tuple[MissionProtocol, Host, MissionStore]:
    store = MissionStore(VehicleStore(None if tmp_path is None else tmp_path / "vehicle-1.json"))
    host = Host()
    return MissionProtocol(store, host), host, store


def acks(out) -> list[int]:
    return [r.value for r in out if isinstance(r, Reply) and r.kind == "MISSION_ACK"]


def kinds(out) -> list[str]:
    return [r.kind if isinstance(r, Reply) else "TEXT" for r in out]


def upload(
    p: MissionProtocol, items: list[MissionItem], mtype: int = MISSION, peer: Peer = GCS, t: float = 0.0
):
    out = p.on_count(LINK, peer, len(items), mtype, t)
    for item in items:
        assert out[-1].kind == "MISSION_REQUEST_INT" and out[-1].value == item.seq, out
        out = p.on_item(LINK, peer, item, t)
    return out


def test_upload_requests_each_item_then_acks_once_and_stores_the_list():
    p, host, store = make()
    out = upload(p, [wp(0), wp(1, 100), wp(2, 200)])
    assert [(t.text) for t in out if isinstance(t, Text)] == ["Flight plan received"]
    assert acks(out) == [C.MAV_MISSION_ACCEPTED]
    assert out[-1].peer == GCS and out[-1].link == LINK and out[-1].mission_type == MISSION
    assert [i.x for i in store.items(MISSION)] == [LAT, LAT + 100, LAT + 200]
    assert host.changed == [MISSION]


def test_download_gives_the_count_then_any_item_in_any_order_with_home_as_item_0():
    p, host, _ = make()
    upload(p, [wp(0, 5), wp(1, 100), wp(2, 200)])
    host.current = 2
    (count,) = p.on_request_list(LINK, GCS, MISSION)
    assert (count.kind, count.value) == ("MISSION_COUNT", 3)
    out2, out0, out1 = (p.on_request_int(LINK, GCS, s, MISSION)[0] for s in (2, 0, 1))  # out of order
    assert (out2.item.x, out2.item.current) == (LAT + 200, 1)  # the current NAV command is flagged
    assert (out0.item.x, out0.item.frame, out0.item.z) == (LAT, C.MAV_FRAME_GLOBAL, 12.5)  # home, not item 0
    assert (out1.item.x, out1.item.current, out1.item.autocontinue) == (LAT + 100, 0, 1)
    beyond = p.on_request_int(LINK, GCS, 3, MISSION)
    assert kinds(beyond) == ["MISSION_COUNT", "MISSION_ACK"] and beyond[0].value == 3
    assert acks(beyond) == [C.MAV_MISSION_ERROR]  # MissionItemProtocol_Waypoints::get_item
    upload(
        p,
        [
            MissionItem(
                0,
                C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                C.MAV_CMD_NAV_RALLY_POINT,
                x=LAT,
                y=LON,
                mission_type=RALLY,
            )
        ],
        RALLY,
    )
    assert kinds(p.on_request_int(LINK, GCS, 1, RALLY)) == ["MISSION_ACK"]  # no count for fence, rally
    assert acks(p.on_request_int(LINK, GCS, 1, RALLY)) == [C.MAV_MISSION_INVALID_SEQUENCE]


def test_the_request_is_resent_after_a_second_and_the_upload_cancelled_after_eight():
    p, _, store = make()
    out = p.on_count(LINK, GCS, 2, MISSION, 100.0)
    assert out[-1].value == 0
    assert p.update(100.0 + RESEND_REQUEST_S) == []  # not yet: strictly more than a second
    again = p.update(100.0 + RESEND_REQUEST_S + 0.01)
    assert kinds(again) == ["MISSION_REQUEST_INT"] and again[0].value == 0
    p.on_item(LINK, GCS, wp(0), 101.5)
    out = p.update(101.5 + UPLOAD_TIMEOUT_S + 0.01)
    assert [t.text for t in out if isinstance(t, Text)] == ["Mission upload timeout"]
    assert acks(out) == [C.MAV_MISSION_OPERATION_CANCELLED]
    assert store.count(MISSION) == 0 and not p.receiving(MISSION)  # nothing half-written kept


def test_an_abandoned_upload_is_replaced_by_a_new_count_from_the_same_ground_station():
    p, _, store = make()
    upload(p, [wp(0), wp(1, 1), wp(2, 2)])
    p.on_count(LINK, GCS, 4, MISSION, 0.0)
    p.on_item(LINK, GCS, wp(0), 0.0)
    p.on_item(LINK, GCS, wp(1, 50), 0.0)  # abandoned half way
    assert [i.x for i in store.items(MISSION)] == [LAT, LAT + 1, LAT + 2]  # the old list stands meanwhile
    out = upload(p, [wp(0), wp(1, 70)])
    assert acks(out) == [C.MAV_MISSION_ACCEPTED]
    assert [i.x for i in store.items(MISSION)] == [LAT, LAT + 70]


def test_another_ground_station_is_denied_while_an_upload_runs_and_downloads_wait_for_it():
    p, _, _ = make()
    p.on_count(LINK, GCS, 3, MISSION, 0.0)
    assert acks(p.on_count("udp", OTHER, 2, MISSION, 0.0)) == [C.MAV_MISSION_DENIED]
    assert acks(p.on_item("udp", OTHER, wp(0), 0.0)) == [C.MAV_MISSION_DENIED]
    assert acks(p.on_request_list(LINK, GCS, MISSION)) == [
        C.MAV_MISSION_DENIED
    ]  # a download during an upload
    assert acks(p.on_request_int(LINK, GCS, 0, MISSION)) == [C.MAV_MISSION_DENIED]
    assert acks(p.on_write_partial(LINK, GCS, 0, 0, MISSION, 0.0)) == [C.MAV_MISSION_DENIED]
    # The fence list is another transfer: not blocked by the mission upload.
    assert kinds(p.on_request_list(LINK, GCS, FENCE)) == ["MISSION_COUNT"]


def test_an_item_out_of_sequence_is_refused_and_the_upload_goes_on():
    p, _, store = make()
    p.on_count(LINK, GCS, 2, MISSION, 0.0)
    assert acks(p.on_item(LINK, GCS, wp(1), 0.0)) == [C.MAV_MISSION_INVALID_SEQUENCE]
    assert p.receiving(MISSION)
    out = p.on_item(LINK, GCS, wp(0), 0.0)
    assert kinds(out) == ["MISSION_REQUEST_INT"] and out[0].value == 1
    assert acks(p.on_item(LINK, GCS, wp(1), 0.0)) == [C.MAV_MISSION_ACCEPTED] and store.count(MISSION) == 2


def test_too_many_items_is_no_space_with_the_limit_said():
    p, _, _ = make()
    out = p.on_count(LINK, GCS, CAPACITY[MISSION] + 1, MISSION, 0.0)
    assert acks(out) == [C.MAV_MISSION_NO_SPACE]
    assert [t.text for t in out if isinstance(t, Text)] == [f"Only {CAPACITY[MISSION]} items are supported"]
    assert not p.receiving(MISSION)


@pytest.mark.parametrize("mtype", [3, 17, C.MAV_MISSION_TYPE_ALL])
def test_an_unknown_mission_type_is_unsupported_for_every_message(mtype):
    p, _, _ = make()
    for out in (
        p.on_count(LINK, GCS, 1, mtype, 0.0),
        p.on_request_list(LINK, GCS, mtype),
        p.on_request_int(LINK, GCS, 0, mtype),
        p.on_clear_all(LINK, GCS, mtype),
        p.on_write_partial(LINK, GCS, 0, 0, mtype, 0.0),
        p.on_item(LINK, GCS, wp(0, mission_type=mtype), 0.0),
    ):
        assert acks(out) == [C.MAV_MISSION_UNSUPPORTED] and out[0].mission_type == mtype


@pytest.mark.parametrize(
    ("item", "result"),
    [
        (wp(1, command=C.MAV_CMD_DO_WINCH), C.MAV_MISSION_UNSUPPORTED),
        (wp(1, frame=C.MAV_FRAME_LOCAL_NED), C.MAV_MISSION_UNSUPPORTED_FRAME),
        (wp(1, param1=math.nan), C.MAV_MISSION_INVALID_PARAM1),
        (wp(1, param2=math.inf), C.MAV_MISSION_INVALID_PARAM2),
        (wp(1, x=910_000_000), C.MAV_MISSION_INVALID_PARAM5_X),
        (wp(1, y=-1_800_000_001), C.MAV_MISSION_INVALID_PARAM6_Y),
        (wp(1, z=math.nan), C.MAV_MISSION_INVALID_PARAM7),
        (wp(1, command=C.MAV_CMD_DO_JUMP, param1=0, param2=1), C.MAV_MISSION_ERROR),
        (wp(1, command=C.MAV_CMD_DO_JUMP, param1=5, param2=1), C.MAV_MISSION_ERROR),
    ],
    ids=["command", "frame", "nan", "inf", "lat", "lon", "alt", "jump-home", "jump-beyond"],
)
def test_a_refused_item_ends_the_upload_with_its_result(item, result):
    p, _, store = make()
    p.on_count(LINK, GCS, 3, MISSION, 0.0)
    p.on_item(LINK, GCS, wp(0), 0.0)
    out = p.on_item(LINK, GCS, item, 0.0)
    assert acks(out) == [result]
    assert not p.receiving(MISSION) and store.count(MISSION) == 0
    assert acks(p.on_item(LINK, GCS, wp(2), 0.0)) == [C.MAV_MISSION_ERROR]  # nothing is being uploaded now


def test_waypoint_yaw_may_be_nan_and_a_jump_within_the_mission_is_taken():
    p, _, store = make()
    jump = wp(2, command=C.MAV_CMD_DO_JUMP, param1=1, param2=3, frame=C.MAV_FRAME_MISSION, x=0, y=0, z=0)
    out = upload(p, [wp(0), wp(1, param4=math.nan), jump])
    assert acks(out) == [C.MAV_MISSION_ACCEPTED]
    assert math.isnan(store.items(MISSION)[1].param4)


def test_mission_item_and_mission_request_are_converted_with_one_warning_each():
    p, _, store = make()

    class Float:
        def __init__(self, seq: int, lat: float) -> None:
            self.seq, self.frame, self.command = seq, C.MAV_FRAME_GLOBAL_RELATIVE_ALT, C.MAV_CMD_NAV_WAYPOINT
            self.current, self.autocontinue = 0, 1
            self.param1 = self.param2 = self.param3 = self.param4 = 0.0
            self.x, self.y, self.z, self.mission_type = lat, -9.22, 10.0, MISSION

    p.on_count(LINK, GCS, 2, MISSION, 0.0)
    first = p.on_item_float(LINK, GCS, Float(0, 38.6936), 0.0)
    second = p.on_item_float(LINK, GCS, Float(1, 38.6937), 0.0)
    texts = [t.text for t in first + second if isinstance(t, Text)]
    assert texts.count("got MISSION_ITEM; GCS should send MISSION_ITEM_INT") == 1
    assert [i.x for i in store.items(MISSION)] == [386936000, 386937000]
    assert acks(p.on_item_float(LINK, GCS, Float(0, 91.0), 0.0)) == [C.MAV_MISSION_INVALID_PARAM5_X]
    r1, r2 = p.on_request(LINK, GCS, 1, MISSION), p.on_request(LINK, GCS, 1, MISSION)
    assert (
        kinds(r1) == ["TEXT", "MISSION_ITEM"]
        and r1[0].text == "got MISSION_REQUEST; use MISSION_REQUEST_INT!"
    )
    assert kinds(r2) == ["MISSION_ITEM"]


def test_partial_write_replaces_a_range_or_appends_and_refuses_one_out_of_range():
    p, _, store = make()
    upload(p, [wp(0), wp(1, 1), wp(2, 2), wp(3, 3)])
    out = p.on_write_partial(LINK, GCS, 2, 2, MISSION, 0.0)
    assert kinds(out) == ["MISSION_REQUEST_INT"] and out[0].value == 2
    assert acks(p.on_item(LINK, GCS, wp(2, 99), 0.0)) == [C.MAV_MISSION_ACCEPTED]
    assert [i.x - LAT for i in store.items(MISSION)] == [0, 1, 99, 3]
    p.on_write_partial(LINK, GCS, 4, 4, MISSION, 0.0)
    p.on_item(LINK, GCS, wp(4, 4), 0.0)
    assert store.count(MISSION) == 5
    bad = p.on_write_partial(LINK, GCS, 3, 7, MISSION, 0.0)
    assert acks(bad) == [C.MAV_MISSION_ERROR] and "Flight plan update rejected" in [t.text for t in bad[:1]]


def test_clear_all_empties_the_list_unless_the_mission_is_running():
    p, host, store = make()
    upload(p, [wp(0), wp(1)])
    host.clearable = False
    assert acks(p.on_clear_all(LINK, GCS, MISSION)) == [C.MAV_MISSION_ERROR] and store.count(MISSION) == 2
    host.clearable = True
    assert acks(p.on_clear_all(LINK, GCS, MISSION)) == [C.MAV_MISSION_ACCEPTED] and store.count(MISSION) == 0
    assert p.on_request_list(LINK, GCS, MISSION)[0].value == 0


def test_guided_and_altitude_items_go_to_the_vehicle_and_are_never_stored():
    p, host, store = make()
    assert acks(p.on_item(LINK, GCS, wp(0, 7, current=2), 0.0)) == [C.MAV_MISSION_ACCEPTED]
    assert acks(p.on_item(LINK, GCS, wp(0, 8, current=3), 0.0)) == [C.MAV_MISSION_ACCEPTED]
    assert [i.x - LAT for i in host.guided] == [7, 8] and store.count(MISSION) == 0
    assert acks(p.on_item(LINK, GCS, wp(0, frame=C.MAV_FRAME_LOCAL_NED, current=2), 0.0)) == [
        C.MAV_MISSION_UNSUPPORTED_FRAME
    ]


def test_set_current_is_echoed_by_mission_current_and_silent_when_refused():
    p, host, _ = make()
    (echo,) = p.on_set_current(LINK, GCS, 2)
    assert (echo.kind, echo.value) == ("MISSION_CURRENT", 2)
    assert p.on_set_current(LINK, GCS, 9) == [] and host.set_to == [2, 9]


def test_fence_polygons_must_be_whole_and_rally_points_relative():
    p, _, store = make()
    vertex = C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
    fence = [
        MissionItem(i, C.MAV_FRAME_GLOBAL, vertex, param1=3, x=LAT + i, y=LON, mission_type=FENCE)
        for i in range(3)
    ]
    assert acks(upload(p, fence, FENCE)) == [C.MAV_MISSION_ACCEPTED] and store.count(FENCE) == 3
    assert acks(upload(p, fence[:2], FENCE)) == [C.MAV_MISSION_ERROR]  # a triangle with two corners
    assert store.count(FENCE) == 3
    rally = MissionItem(
        0,
        C.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        C.MAV_CMD_NAV_RALLY_POINT,
        x=LAT,
        y=LON,
        z=20.0,
        mission_type=RALLY,
    )
    assert acks(upload(p, [rally], RALLY)) == [C.MAV_MISSION_ACCEPTED]
    p.on_count(LINK, GCS, 1, RALLY, 0.0)
    absolute = MissionItem(0, C.MAV_FRAME_GLOBAL, C.MAV_CMD_NAV_RALLY_POINT, x=LAT, y=LON, mission_type=RALLY)
    assert acks(p.on_item(LINK, GCS, absolute, 0.0)) == [C.MAV_MISSION_UNSUPPORTED_FRAME]


def test_the_lists_are_kept_in_the_state_file_and_read_back(tmp_path):
    p, _, _ = make(tmp_path)
    upload(p, [wp(0), wp(1, 11, param4=math.nan), wp(2, 22)])
    again = MissionStore(VehicleStore(tmp_path / "vehicle-1.json"))
    items = again.items(MISSION)
    assert [i.x - LAT for i in items] == [0, 11, 22] and math.isnan(items[1].param4)
    assert items[2] == wp(2, 22)


def test_a_z_that_is_no_altitude_may_be_nan_and_is_kept_in_strict_json(tmp_path):
    # A DO command's z is not a location: MAVProxy and QGC send 0 or NaN there; the state file is
    # strict JSON (no NaN), so the value must survive as something float() reads back.
    p, _, _ = make(tmp_path)
    speed = MissionItem(
        1, C.MAV_FRAME_MISSION, C.MAV_CMD_DO_CHANGE_SPEED, param1=1.0, param2=2.0, param3=-1.0, z=math.nan
    )
    assert acks(upload(p, [wp(0), speed])) == [C.MAV_MISSION_ACCEPTED]
    again = MissionStore(VehicleStore(tmp_path / "vehicle-1.json")).items(MISSION)
    assert again[1].command == C.MAV_CMD_DO_CHANGE_SPEED and math.isnan(again[1].z)


def test_a_state_file_that_cannot_be_written_is_an_error_and_the_list_stays_as_it_was(tmp_path):
    p, host, store = make(tmp_path)
    assert acks(upload(p, [wp(0), wp(1, 1)])) == [C.MAV_MISSION_ACCEPTED]
    # A directory where the file is: the atomic replace fails for any user, root included.
    (tmp_path / "vehicle-1.json").unlink()
    (tmp_path / "vehicle-1.json").mkdir()
    out = upload(p, [wp(0), wp(1, 5), wp(2, 6)])
    assert acks(out) == [C.MAV_MISSION_ERROR]
    assert any(isinstance(t, Text) and "cannot write" in t.text for t in out)
    assert [i.x - LAT for i in store.items(MISSION)] == [0, 1] and host.changed == [MISSION]
