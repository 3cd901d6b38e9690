"""Uploading a mission to a vehicle over its ``VehicleLink``: the MAVLink mission protocol's upload
(MISSION_COUNT, a MISSION_ITEM_INT for each MISSION_REQUEST_INT, the vehicle's MISSION_ACK), as a
ground station does it (https://mavlink.io/en/services/mission.html), with QGroundControl's retry:
MISSION_COUNT again when the vehicle has not asked for anything within ``REQUEST_WAIT_S``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

from groundstation.mission.export import ExportItem
from groundstation.vehicles.link import LinkError, VehicleLink, mavlink

REQUEST_WAIT_S = 1.5  # QGroundControl's PlanManager ack time-out
RETRIES = 5  # ... and its retry count
_RESULT_NAMES = {k: v.name for k, v in mavlink.enums["MAV_MISSION_RESULT"].items()}


def upload_mission(link: VehicleLink, items: Sequence[ExportItem]) -> None:
    """Upload ``items`` (item 0 = home) as the vehicle's mission; raises LinkError unless accepted."""
    mav = link.mav
    target = link.target_system
    retries = 0
    mav.mav.mission_count_send(target, 1, len(items), mavlink.MAV_MISSION_TYPE_MISSION)
    deadline = time.monotonic() + REQUEST_WAIT_S
    while True:
        msg = mav.recv_match(
            type=["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], blocking=True, timeout=0.2
        )
        if msg is None or msg.get_srcSystem() != target or getattr(msg, "mission_type", 0) != 0:
            if time.monotonic() > deadline:
                retries += 1
                if retries > RETRIES:
                    raise LinkError(f"{link.connection}: no reply to the mission upload ({RETRIES} retries)")
                mav.mav.mission_count_send(target, 1, len(items), mavlink.MAV_MISSION_TYPE_MISSION)
                deadline = time.monotonic() + REQUEST_WAIT_S
            continue
        deadline = time.monotonic() + REQUEST_WAIT_S
        if msg.get_type() == "MISSION_ACK":
            if msg.type != mavlink.MAV_MISSION_ACCEPTED:
                name = _RESULT_NAMES.get(msg.type, str(msg.type))
                raise LinkError(f"{link.connection}: mission upload refused ({name})")
            return
        if not 0 <= msg.seq < len(items):
            raise LinkError(f"{link.connection}: the vehicle asked for item {msg.seq} of {len(items)}")
        it = items[msg.seq]
        mav.mav.mission_item_int_send(
            target,
            1,
            msg.seq,
            it.frame,
            it.command,
            int(msg.seq == 0),
            1,
            *it.params,
            int(round(it.lat_deg * 1e7)),
            int(round(it.lon_deg * 1e7)),
            it.alt_m,
            mavlink.MAV_MISSION_TYPE_MISSION,
        )
