"""MAVLink routing between the vehicle's links, as ArduPilot's MAVLink_routing.cpp does it
(docs/reference/ardupilot.md §12).

Every packet teaches a route: its (sysid, compid) is reachable on the link it came in on. Then:

- a HEARTBEAT of another system goes out on every link that has received anything, except the
  one it came in on and those that system is known on (so routes propagate);
- RADIO, RADIO_STATUS and ADSB_VEHICLE are not forwarded;
- a packet without a target, or for target system 0, goes out on every other link with a route;
- a packet for another system goes out on the links where that system is known; one for this
  system but another component, on the links where that component is known;
- it is handled here when it has no target, a broadcast or this vehicle's target, or when it is
  for this system and nothing else took it. (Stricter than ArduPilot in one case: a packet for this
  system and a component never seen is not handled here, as the handlers check the component.)

Packets are forwarded as they arrived (header, sequence and signature untouched), and only to a
link with room for them: a TCP client with a backlog loses forwarded packets, not its link.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

if TYPE_CHECKING:
    from autopilot.mavlink.links import Link

_NOT_FORWARDED = frozenset({mavlink.MAVLINK_MSG_ID_RADIO, mavlink.MAVLINK_MSG_ID_RADIO_STATUS,
                            mavlink.MAVLINK_MSG_ID_ADSB_VEHICLE})
_HEARTBEAT = mavlink.MAVLINK_MSG_ID_HEARTBEAT
MAX_ROUTES = 20  # MAVLINK_MAX_ROUTES: further sources are not learned


class Router:
    """Learned routes ((sysid, compid) -> the links they were heard on) and forwarding."""

    def __init__(self, sysid: int, compid: int) -> None:
        self.sysid = sysid
        self.compid = compid
        self.routes: dict[tuple[int, int], list[Link]] = {}
        self.forwarded = 0
        self.not_forwarded = 0

    def drop_link(self, link: Link) -> None:
        for links in self.routes.values():
            if link in links:
                links.remove(link)

    def route(self, link: Link, msg: Any, links: list[Link]) -> None:
        """Learn from ``msg`` (arrived on ``link``) and forward it where ArduPilot would."""
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if src == (self.sysid, self.compid):
            return  # our own packets looped back
        known = self.routes.get(src)
        if known is None:
            if src[0] != 0 and len(self.routes) < MAX_ROUTES:
                self.routes[src] = [link]
        elif link not in known:
            known.append(link)
        if len(links) < 2:
            return  # nowhere else to send anything
        msg_id = msg.get_msgId()
        if msg_id in _NOT_FORWARDED:
            return
        if msg_id == _HEARTBEAT:
            sources = self.routes.get(src, ())
            for out in links:
                if out is not link and not out.closed and out.rx_packets and out not in sources:
                    self._send(out, msg)
            return
        ts = getattr(msg, "target_system", -1)
        tc = getattr(msg, "target_component", -1)
        broadcast = ts in (0, -1)
        if not broadcast and ts == self.sysid and tc in (0, -1, self.compid):
            return  # only for us
        sent: list[Link] = []
        for (sysid, compid), where in self.routes.items():
            if broadcast or (sysid == ts and (tc in (0, -1) or compid == tc or ts != self.sysid)):
                for out in where:
                    if out is not link and out not in sent and not out.closed:
                        sent.append(out)
                        self._send(out, msg)

    def _send(self, out: Link, msg: Any) -> None:
        buf = bytes(msg.get_msgbuf())
        if not out.has_room(len(buf)):
            self.not_forwarded += 1  # no payload space (check_and_forward skips such a channel)
            return
        out.write(buf)
        self.forwarded += 1
