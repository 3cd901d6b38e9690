"""The endpoint's mission glue: MISSION_* and SET_ATTITUDE_TARGET in, the protocol's replies out.

The endpoint routes the messages here (``MISSION_HANDLERS``); this module decodes them for
``autopilot.mission.protocol`` and encodes what it returns on the link the request came from. The
protocol's timers run on the wall clock (``time.monotonic``): a transfer is an exchange with a ground
station living in wall time, and it must go on while a lockstep vehicle's sim time stands still.
MISSION_ITEM_REACHED goes to every link as soon as a command completes; MISSION_CURRENT is a stream
(EXT_STAT, as in ArduPilot) built by ``mission_current``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, Any

from autopilot.mission.items import MISSION, MissionItem, float_xy
from autopilot.mission.protocol import Out, Peer, Reply, Text

if TYPE_CHECKING:
    from autopilot.mavlink.endpoint import MavlinkEndpoint
    from autopilot.mavlink.links import Link


def _peer(msg: Any) -> Peer:
    return Peer(msg.get_srcSystem(), msg.get_srcComponent())


def _mtype(msg: Any) -> int:
    return int(getattr(msg, "mission_type", MISSION))


def send(ep: MavlinkEndpoint, outs: Iterable[Out]) -> None:
    """Encode and send the protocol's output: replies on their link, texts on theirs or on all."""
    for out in outs:
        if isinstance(out, Text):
            if out.link is None:
                ep.fw.say(out.text, out.severity)
            else:
                link = out.link
                if not link.closed:  # type: ignore[attr-defined]
                    payload = out.text.encode("utf-8", "replace")[:50]
                    ep.reply(link, link.mav.statustext_encode(out.severity, payload))  # type: ignore[attr-defined]
            continue
        link = out.link
        if link.closed:  # type: ignore[attr-defined]
            continue
        ep.reply(link, _encode(link.mav, out, ep.fw))  # type: ignore[attr-defined]
    ep.drain_firmware()  # texts queued through the firmware


def _encode(mav: Any, r: Reply, fw: Any) -> Any:
    ts, tc = r.peer.sysid, r.peer.compid
    if r.kind == "MISSION_ACK":
        return mav.mission_ack_encode(ts, tc, r.value, r.mission_type)
    if r.kind == "MISSION_COUNT":
        return mav.mission_count_encode(ts, tc, r.value, r.mission_type)
    if r.kind == "MISSION_REQUEST_INT":
        return mav.mission_request_int_encode(ts, tc, r.value, r.mission_type)
    if r.kind == "MISSION_CURRENT":
        return mission_current(mav, fw, seq=r.value)
    item = r.item
    assert item is not None
    if r.kind == "MISSION_ITEM":
        x, y = float_xy(item)
        return mav.mission_item_encode(
            ts,
            tc,
            item.seq,
            item.frame,
            item.command,
            item.current,
            item.autocontinue,
            *item.params,
            x,
            y,
            item.z,
            item.mission_type,
        )
    return mav.mission_item_int_encode(
        ts,
        tc,
        item.seq,
        item.frame,
        item.command,
        item.current,
        item.autocontinue,
        *item.params,
        item.x,
        item.y,
        item.z,
        item.mission_type,
    )


def mission_current(mav: Any, fw: Any, seq: int | None = None) -> Any:
    """MISSION_CURRENT for ``fw`` (seq overridden for the echo of a MISSION_SET_CURRENT)."""
    cur, total, state, mode = fw.missions.mission_current()
    return mav.mission_current_encode(cur if seq is None else seq, total, state, mode)


def update(ep: MavlinkEndpoint) -> None:
    """The protocol's timers, and the MISSION_ITEM_REACHED of the commands completed since."""
    missions = ep.fw.missions
    outs = missions.protocol.update(time.monotonic())
    if outs:
        send(ep, outs)
    if missions.reached:
        reached, missions.reached = missions.reached, []
        for seq in reached:
            ep.broadcast(lambda mav, s=seq: mav.mission_item_reached_encode(s))


# ---------------------------------------------------------------- handlers (endpoint, link, msg)
def _wrap(handle: Callable[[MavlinkEndpoint, Link, Any], list[Out]]) -> Callable[..., None]:
    def handler(ep: MavlinkEndpoint, link: Link, msg: Any) -> None:
        if not ep.for_us(msg):
            return
        send(ep, handle(ep, link, msg))

    return handler


def _count(ep: MavlinkEndpoint, link: Link, msg: Any) -> list[Out]:
    return ep.fw.missions.protocol.on_count(link, _peer(msg), int(msg.count), _mtype(msg), time.monotonic())


def _request_list(ep: MavlinkEndpoint, link: Link, msg: Any) -> list[Out]:
    return ep.fw.missions.protocol.on_request_list(link, _peer(msg), _mtype(msg))


def _request_int(ep: MavlinkEndpoint, link: Link, msg: Any) -> list[Out]:
    return ep.fw.missions.protocol.on_request_int(link, _peer(msg), int(msg.seq), _mtype(msg))


def _request(ep: MavlinkEndpoint, link: Link, msg: Any) -> list[Out]:
    return ep.fw.missions.protocol.on_request(link, _peer(msg), int(msg.seq), _mtype(msg))


def _item_int(ep: MavlinkEndpoint, link: Link, msg: Any) -> list[Out]:
    item = MissionItem.from_message(msg)
    return ep.fw.missions.protocol.on_item(link, _peer(msg), item, time.monotonic())


def _item(ep: MavlinkEndpoint, link: Link, msg: Any) -> list[Out]:
    return ep.fw.missions.protocol.on_item_float(link, _peer(msg), msg, time.monotonic())


def _partial(ep: MavlinkEndpoint, link: Link, msg: Any) -> list[Out]:
    protocol = ep.fw.missions.protocol
    return protocol.on_write_partial(
        link, _peer(msg), int(msg.start_index), int(msg.end_index), _mtype(msg), time.monotonic()
    )


def _clear_all(ep: MavlinkEndpoint, link: Link, msg: Any) -> list[Out]:
    return ep.fw.missions.protocol.on_clear_all(link, _peer(msg), _mtype(msg))


def _set_current(ep: MavlinkEndpoint, link: Link, msg: Any) -> list[Out]:
    return ep.fw.missions.protocol.on_set_current(link, _peer(msg), int(msg.seq))


def _ack(ep: MavlinkEndpoint, link: Link, msg: Any) -> list[Out]:
    return ep.fw.missions.protocol.on_ack(link, _peer(msg), _mtype(msg))


def _attitude_target(ep: MavlinkEndpoint, link: Link, msg: Any) -> list[Out]:
    q = tuple(float(v) for v in msg.q)
    rates = (float(msg.body_roll_rate), float(msg.body_pitch_rate), float(msg.body_yaw_rate))
    if all(math.isfinite(v) for v in (*q, *rates)):
        ep.fw.attitude_target(int(msg.type_mask), q, rates, float(msg.thrust))  # type: ignore[arg-type]
    return []


MISSION_HANDLERS: dict[str, Callable[..., None]] = {
    "MISSION_COUNT": _wrap(_count),
    "MISSION_REQUEST_LIST": _wrap(_request_list),
    "MISSION_REQUEST_INT": _wrap(_request_int),
    "MISSION_REQUEST": _wrap(_request),
    "MISSION_ITEM_INT": _wrap(_item_int),
    "MISSION_ITEM": _wrap(_item),
    "MISSION_WRITE_PARTIAL_LIST": _wrap(_partial),
    "MISSION_CLEAR_ALL": _wrap(_clear_all),
    "MISSION_SET_CURRENT": _wrap(_set_current),
    "MISSION_ACK": _wrap(_ack),
    "SET_ATTITUDE_TARGET": _wrap(_attitude_target),
}
