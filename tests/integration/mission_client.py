"""A pymavlink mission client for the tests: upload and download as the MAVLink mission protocol
says a ground station does (https://mavlink.io/en/services/mission.html), every wait bounded.

Import it normally: ``from tests.integration import mission_client as mc``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

from pymavlink import mavextra

from tests.integration import sitl_helpers as h

mavlink = h.mavlink
MISSION = mavlink.MAV_MISSION_TYPE_MISSION
FENCE = mavlink.MAV_MISSION_TYPE_FENCE
RALLY = mavlink.MAV_MISSION_TYPE_RALLY
HOME = (38.6936, -9.22)  # the SITL's default home


def latlon_e7(north: float, east: float, home: tuple[float, float] = HOME) -> tuple[int, int]:
    lat, lon = mavextra.gps_offset(home[0], home[1], east, north)
    return int(round(lat * 1e7)), int(round(lon * 1e7))


def item(
    seq: int,
    command: int = mavlink.MAV_CMD_NAV_WAYPOINT,
    north: float = 0.0,
    east: float = 0.0,
    z: float = 5.0,
    *,
    frame: int = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    params: Sequence[float] = (0.0, 0.0, 0.0, math.nan),
    mission_type: int = MISSION,
) -> dict[str, Any]:
    """A MISSION_ITEM_INT's fields; north/east are metres from home (0, 0 = no position)."""
    x, y = latlon_e7(north, east) if (north or east) else (0, 0)
    return dict(
        seq=seq, frame=frame, command=command, params=tuple(params), x=x, y=y, z=z, mission_type=mission_type
    )


def send_item(conn: Any, it: dict[str, Any], *, current: int = 0) -> None:
    conn.mav.mission_item_int_send(
        conn.target_system,
        1,
        it["seq"],
        it["frame"],
        it["command"],
        current,
        1,
        *it["params"],
        it["x"],
        it["y"],
        it["z"],
        it["mission_type"],
    )


def wait(conn: Any, types: str | Sequence[str], timeout_s: float = 5.0, cond=None) -> Any:
    """The vehicle's next message of ``types`` meeting ``cond`` (wall bound; None if none came)."""
    wanted = [types] if isinstance(types, str) else list(types)
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        msg = conn.recv_match(type=wanted, blocking=True, timeout=0.2)
        if msg is None or msg.get_srcComponent() != 1:
            continue
        if cond is None or cond(msg):
            return msg
    return None


def upload(
    conn: Any, items: Sequence[dict[str, Any]], mission_type: int = MISSION, timeout_s: float = 5.0
) -> int:
    """MISSION_COUNT, an item for each request, and the MISSION_ACK's result."""
    conn.mav.mission_count_send(conn.target_system, 1, len(items), mission_type)
    while True:
        msg = wait(
            conn,
            ["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"],
            timeout_s,
            lambda m: m.mission_type == mission_type,
        )
        assert msg is not None, f"no request or ack within {timeout_s} s during an upload"
        if msg.get_type() == "MISSION_ACK":
            return int(msg.type)
        send_item(conn, items[msg.seq])


def download(conn: Any, mission_type: int = MISSION, timeout_s: float = 5.0) -> list[Any]:
    """MISSION_REQUEST_LIST, each item with MISSION_REQUEST_INT, then our MISSION_ACK."""
    conn.mav.mission_request_list_send(conn.target_system, 1, mission_type)
    count = wait(conn, "MISSION_COUNT", timeout_s, lambda m: m.mission_type == mission_type)
    assert count is not None, f"no MISSION_COUNT within {timeout_s} s"
    out = []
    for seq in range(count.count):
        conn.mav.mission_request_int_send(conn.target_system, 1, seq, mission_type)
        msg = wait(
            conn,
            "MISSION_ITEM_INT",
            timeout_s,
            lambda m, s=seq: m.seq == s and m.mission_type == mission_type,
        )
        assert msg is not None, f"no MISSION_ITEM_INT {seq} within {timeout_s} s"
        out.append(msg)
    conn.mav.mission_ack_send(conn.target_system, 1, mavlink.MAV_MISSION_ACCEPTED, mission_type)
    return out
