"""The MAVLink mission protocol (mission, fence and rally) as a pure state machine.

Each ``on_*`` method takes one decoded message with the link it came on (any token: the endpoint's
``Link``) and its sender, and returns what to send back: ``Reply`` values the endpoint encodes and
writes to that link, and ``Text`` values (STATUSTEXT). ``update(now_s)`` runs the timers. Nothing here
touches a socket or a clock: times are given, so tests drive it directly (tests/autopilot).

The behaviour is ArduPilot's (``libraries/GCS_MAVLink/MissionItemProtocol*.cpp`` and
``GCS_Common.cpp``; docs/reference/ardupilot.md §8.1):

- upload: MISSION_COUNT, then the vehicle asks for each item with MISSION_REQUEST_INT, resends the
  request after 1 s without the item, gives up 8 s after the last item (MISSION_ACK
  OPERATION_CANCELLED and "Mission upload timeout"), and ends with one MISSION_ACK carrying the result;
- one upload per mission type at a time: the uploading ground station may restart it with a new
  MISSION_COUNT, anyone else is DENIED, and so are downloads and partial writes meanwhile;
- an item out of sequence gets INVALID_SEQUENCE and the upload goes on; a refused item ends the upload
  with its result (UNSUPPORTED, UNSUPPORTED_FRAME, INVALID_PARAMn, ERROR for a bad DO_JUMP); more items
  than fit: NO_SPACE with "Only N items are supported";
- download: MISSION_COUNT, then each MISSION_REQUEST_INT (in any order) gets its MISSION_ITEM_INT;
  item 0 of the mission is always home; a seq beyond the mission gets MISSION_COUNT again and
  ERROR (beyond the fence or rally list: INVALID_SEQUENCE); MISSION_REQUEST (not INT) is answered
  with MISSION_ITEM and, once, "got MISSION_REQUEST; use MISSION_REQUEST_INT!"; MISSION_ITEM is taken
  as MISSION_ITEM_INT with, once, "got MISSION_ITEM; GCS should send MISSION_ITEM_INT";
- MISSION_ITEM_INT with current = 2 is a guided go-to and current = 3 an altitude change, answered
  with MISSION_ACK, never stored;
- MISSION_CLEAR_ALL, MISSION_WRITE_PARTIAL_LIST, MISSION_SET_CURRENT (answered with MISSION_CURRENT);
  an unknown mission type gets MISSION_ACK UNSUPPORTED.

Where we differ (docs/sitl.md, "Missions"): items are requested with MISSION_REQUEST_INT (ArduPilot
sends MISSION_REQUEST, answered with MISSION_ITEM_INT all the same); an upload is kept aside and
replaces the stored list only when it completes (ArduPilot rewrites the mission item by item, so an
abandoned upload leaves a mix);
an unknown mission type in a MISSION_REQUEST(_INT) is answered with UNSUPPORTED (ArduPilot is silent);
and the stored items are returned as uploaded (ArduPilot re-encodes them from its compact storage).
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mission.items import (
    ACCEPTED,
    FENCE,
    MISSION,
    RALLY,
    MissionItem,
    from_float_item,
    validate,
)
from autopilot.mission.store import MissionStore
from autopilot.storage import StorageError

UPLOAD_TIMEOUT_S = 8.0  # MissionItemProtocol.h: upload_timeout_ms
RESEND_REQUEST_S = 1.0  # MissionItemProtocol::update: 1000 ms (+ the link's stream slowdown, 0 here)
GUIDED_ITEM = 2  # MISSION_ITEM_INT.current: a guided-mode go-to (GCS_Common.cpp handle_mission_item)
CHANGE_ALT_ITEM = 3  # ... an altitude change only

_TIMEOUT_TEXT = {
    MISSION: "Mission upload timeout",
    FENCE: "Fence upload timeout",
    RALLY: "Rally upload timeout",
}
_RECEIVED_TEXT = {MISSION: "Flight plan received", RALLY: "Rally points received"}


@dataclass(frozen=True, slots=True)
class Peer:
    """The ground station a message came from (and replies go to)."""

    sysid: int
    compid: int


@dataclass(frozen=True, slots=True)
class Reply:
    """One message for ``peer`` on ``link``. ``kind`` is the MAVLink message: MISSION_ACK
    (``value`` = MAV_MISSION_RESULT), MISSION_COUNT (``value`` = count), MISSION_REQUEST_INT
    (``value`` = seq), MISSION_ITEM_INT / MISSION_ITEM (``item``), MISSION_CURRENT (``value`` = seq)."""

    link: Hashable
    peer: Peer
    kind: str
    mission_type: int
    value: int = 0
    item: MissionItem | None = None


@dataclass(frozen=True, slots=True)
class Text:
    """A STATUSTEXT; ``link`` None = every link."""

    severity: int
    text: str
    link: Hashable | None = None


Out = Reply | Text


class MissionHost(Protocol):
    """What the protocol asks of the vehicle (the firmware's mission support)."""

    def home_item(self) -> MissionItem:
        """Item 0 of a mission download: home, as NAV_WAYPOINT in MAV_FRAME_GLOBAL."""
        ...

    def current_nav_index(self) -> int:
        """The mission's current NAV command (the download's ``current`` flag)."""
        ...

    def mission_clearable(self) -> bool:
        """False while AUTO runs the mission (``AP_Mission::clear`` refuses then)."""
        ...

    def set_current(self, seq: int) -> bool:
        """MISSION_SET_CURRENT; False when ``seq`` is not a command of the mission."""
        ...

    def guided_request(self, item: MissionItem) -> bool:
        """A MISSION_ITEM_INT with current = 2: go there in GUIDED; False when refused."""
        ...

    def change_alt_request(self, item: MissionItem) -> None:
        """A MISSION_ITEM_INT with current = 3."""
        ...

    def mission_changed(self, mission_type: int) -> None:
        """A list was replaced or cleared."""
        ...


@dataclass
class _Upload:
    link: Hashable
    peer: Peer
    first: int  # first and last seq to request
    last: int
    next: int  # the seq asked for
    items: list[MissionItem | None]  # the list being built (kept aside until complete)
    last_receive_s: float
    last_request_s: float


@dataclass
class _TypeState:
    upload: _Upload | None = None
    warned: set[str] = field(default_factory=set)  # deprecation texts sent (once per upload)


class MissionProtocol:
    """The mission microservice of one vehicle."""

    def __init__(self, store: MissionStore, host: MissionHost) -> None:
        self.store = store
        self.host = host
        self._state = {MISSION: _TypeState(), FENCE: _TypeState(), RALLY: _TypeState()}

    # ---------------------------------------------------------------- helpers
    def receiving(self, mtype: int) -> bool:
        return self._state[mtype].upload is not None

    @staticmethod
    def _ack(link: Hashable, peer: Peer, mtype: int, result: int) -> Reply:
        return Reply(link, peer, "MISSION_ACK", mtype, result)

    def _unknown(self, link: Hashable, peer: Peer, mtype: int) -> list[Out] | None:
        if mtype in self._state:
            return None
        return [self._ack(link, peer, mtype, mavlink.MAV_MISSION_UNSUPPORTED)]

    def _request(self, up: _Upload, mtype: int, now_s: float) -> Reply:
        up.last_request_s = now_s
        return Reply(up.link, up.peer, "MISSION_REQUEST_INT", mtype, up.next)

    def _cancel_upload(self, link: Hashable, peer: Peer, mtype: int) -> list[Out] | None:
        """Nothing, or the refusal when another ground station is uploading this type; the same one
        restarting drops its upload (MissionItemProtocol::cancel_upload)."""
        up = self._state[mtype].upload
        if up is None:
            return None
        if up.peer != peer:
            return [self._ack(link, peer, mtype, mavlink.MAV_MISSION_DENIED)]
        self._state[mtype].upload = None
        return None

    # ---------------------------------------------------------------- upload
    def on_count(self, link: Hashable, peer: Peer, count: int, mtype: int, now_s: float) -> list[Out]:
        refused = self._unknown(link, peer, mtype) or self._cancel_upload(link, peer, mtype)
        if refused:
            return refused
        capacity = self.store.capacity(mtype)
        if count > capacity:
            return [
                self._ack(link, peer, mtype, mavlink.MAV_MISSION_NO_SPACE),
                Text(mavlink.MAV_SEVERITY_WARNING, f"Only {capacity} items are supported"),
            ]
        state = self._state[mtype]
        state.warned.clear()
        if count == 0:
            return self._complete(link, peer, mtype, [])
        up = _Upload(link, peer, 0, count - 1, 0, [None] * count, now_s, now_s)
        state.upload = up
        return [self._request(up, mtype, now_s)]

    def on_write_partial(
        self, link: Hashable, peer: Peer, start: int, end: int, mtype: int, now_s: float
    ) -> list[Out]:
        refused = self._unknown(link, peer, mtype)
        if refused:
            return refused
        if self.receiving(mtype):
            return [self._ack(link, peer, mtype, mavlink.MAV_MISSION_DENIED)]
        count = self.store.count(mtype)
        if start > count or end > count or end < start or start < 0:
            return [
                Text(mavlink.MAV_SEVERITY_WARNING, "Flight plan update rejected"),
                self._ack(link, peer, mtype, mavlink.MAV_MISSION_ERROR),
            ]
        items: list[MissionItem | None] = list(self.store.items(mtype))
        if end == count:
            items.append(None)  # end_index == count appends one item
        state = self._state[mtype]
        state.warned.clear()
        up = _Upload(link, peer, start, end, start, items, now_s, now_s)
        state.upload = up
        return [self._request(up, mtype, now_s)]

    def on_item_float(self, link: Hashable, peer: Peer, msg: object, now_s: float) -> list[Out]:
        """MISSION_ITEM: converted to MISSION_ITEM_INT first."""
        item, result = from_float_item(msg)
        mtype = int(getattr(msg, "mission_type", MISSION))
        if item is None:
            return [self._ack(link, peer, mtype, result)]
        out: list[Out] = []
        state = self._state.get(mtype)
        if state is not None and "item" not in state.warned:
            state.warned.add("item")
            out.append(
                Text(mavlink.MAV_SEVERITY_WARNING, "got MISSION_ITEM; GCS should send MISSION_ITEM_INT")
            )
        return out + self.on_item(link, peer, item, now_s)

    def on_item(self, link: Hashable, peer: Peer, item: MissionItem, now_s: float) -> list[Out]:
        mtype = item.mission_type
        if mtype == MISSION and item.current in (GUIDED_ITEM, CHANGE_ALT_ITEM):
            return [self._ack(link, peer, MISSION, self._guided(item))]
        refused = self._unknown(link, peer, mtype)
        if refused:
            return refused
        up = self._state[mtype].upload
        if up is None:
            return [self._ack(link, peer, mtype, mavlink.MAV_MISSION_ERROR)]
        if item.seq != up.next:
            return [self._ack(link, peer, mtype, mavlink.MAV_MISSION_INVALID_SEQUENCE)]
        if peer != up.peer:
            return [self._ack(link, peer, mtype, mavlink.MAV_MISSION_DENIED)]
        result = validate(item)
        if result == ACCEPTED:
            result = self._check_jump(item, len(up.items))
        if result != ACCEPTED:
            self._state[mtype].upload = None
            return [self._ack(link, peer, mtype, result)]
        up.items[item.seq] = item
        up.last_receive_s = now_s
        up.next += 1
        if up.next > up.last:
            self._state[mtype].upload = None
            return self._complete(link, peer, mtype, up.items)
        return [self._request(up, mtype, now_s)]

    @staticmethod
    def _check_jump(item: MissionItem, final_count: int) -> int:
        """A DO_JUMP must land on an item of the mission other than home
        (MissionItemProtocol_Waypoints::append_item / replace_item)."""
        if item.mission_type != MISSION or item.command != mavlink.MAV_CMD_DO_JUMP:
            return ACCEPTED
        target = int(item.param1)
        if target == 0 or target >= final_count:
            return mavlink.MAV_MISSION_ERROR
        return ACCEPTED

    def _guided(self, item: MissionItem) -> int:
        result = validate(item)
        if result != ACCEPTED:
            return result
        if item.current == GUIDED_ITEM:
            return ACCEPTED if self.host.guided_request(item) else mavlink.MAV_MISSION_ERROR
        self.host.change_alt_request(item)
        return ACCEPTED

    def _complete(
        self, link: Hashable, peer: Peer, mtype: int, items: Sequence[MissionItem | None]
    ) -> list[Out]:
        out: list[Out] = []
        if any(i is None for i in items) or (mtype == FENCE and not _fence_polygons_ok(items)):  # type: ignore[arg-type]
            return [self._ack(link, peer, mtype, mavlink.MAV_MISSION_ERROR)]
        try:
            self.store.replace(mtype, items)  # type: ignore[arg-type]
        except StorageError as exc:  # the state file cannot be written: the list is not kept
            return [
                Text(mavlink.MAV_SEVERITY_CRITICAL, str(exc)[:50]),
                self._ack(link, peer, mtype, mavlink.MAV_MISSION_ERROR),
            ]
        self.host.mission_changed(mtype)
        text = _RECEIVED_TEXT.get(mtype)
        if text:
            out.append(Text(mavlink.MAV_SEVERITY_INFO, text, link))
        out.append(self._ack(link, peer, mtype, ACCEPTED))
        return out

    # ---------------------------------------------------------------- download
    def on_request_list(self, link: Hashable, peer: Peer, mtype: int) -> list[Out]:
        refused = self._unknown(link, peer, mtype)
        if refused:
            return refused
        if self.receiving(mtype):
            return [self._ack(link, peer, mtype, mavlink.MAV_MISSION_DENIED)]
        return [Reply(link, peer, "MISSION_COUNT", mtype, self.store.count(mtype))]

    def on_request_int(self, link: Hashable, peer: Peer, seq: int, mtype: int) -> list[Out]:
        refused = self._unknown(link, peer, mtype)
        if refused:
            return refused
        if self.receiving(mtype):
            return [self._ack(link, peer, mtype, mavlink.MAV_MISSION_DENIED)]
        return self._item_reply(link, peer, seq, mtype, "MISSION_ITEM_INT")

    def on_request(self, link: Hashable, peer: Peer, seq: int, mtype: int) -> list[Out]:
        """MISSION_REQUEST (deprecated): answered with MISSION_ITEM, as ArduPilot does (which does
        not check for an upload under way here)."""
        refused = self._unknown(link, peer, mtype)
        if refused:
            return refused
        out = self._item_reply(link, peer, seq, mtype, "MISSION_ITEM")
        state = self._state[mtype]
        if out[-1].kind == "MISSION_ITEM" and "request" not in state.warned:  # type: ignore[union-attr]
            state.warned.add("request")
            out.insert(0, Text(mavlink.MAV_SEVERITY_WARNING, "got MISSION_REQUEST; use MISSION_REQUEST_INT!"))
        return out

    def _item_reply(self, link: Hashable, peer: Peer, seq: int, mtype: int, kind: str) -> list[Out]:
        items = self.store.items(mtype)
        home_slot = mtype == MISSION and seq == 0  # home can always be read
        if not home_slot and not 0 <= seq < len(items):
            if mtype != MISSION:  # MissionItemProtocol_Fence/_Rally::get_item
                return [self._ack(link, peer, mtype, mavlink.MAV_MISSION_INVALID_SEQUENCE)]
            return [  # MissionItemProtocol_Waypoints::get_item: the real size, then ERROR
                Reply(link, peer, "MISSION_COUNT", mtype, len(items)),
                self._ack(link, peer, mtype, mavlink.MAV_MISSION_ERROR),
            ]
        item = self.host.home_item() if home_slot else items[seq]
        current = 1 if mtype == MISSION and seq == self.host.current_nav_index() else 0
        item = MissionItem(
            seq,
            item.frame,
            item.command,
            current,
            1,  # ArduPilot reports autocontinue = 1 for everything it stores
            *item.params,
            item.x,
            item.y,
            item.z,
            mtype,
        )
        return [Reply(link, peer, kind, mtype, seq, item)]

    def on_ack(self, link: Hashable, peer: Peer, mtype: int) -> list[Out]:
        """The ground station's MISSION_ACK closing a download: nothing to do."""
        return []

    # ---------------------------------------------------------------- clear, set current
    def on_clear_all(self, link: Hashable, peer: Peer, mtype: int) -> list[Out]:
        refused = self._unknown(link, peer, mtype) or self._cancel_upload(link, peer, mtype)
        if refused:
            return refused
        if mtype == MISSION and not self.host.mission_clearable():
            return [self._ack(link, peer, mtype, mavlink.MAV_MISSION_ERROR)]
        self.store.clear(mtype)
        self.host.mission_changed(mtype)
        return [self._ack(link, peer, mtype, ACCEPTED)]

    def on_set_current(self, link: Hashable, peer: Peer, seq: int) -> list[Out]:
        """MISSION_SET_CURRENT: a message without an ACK; the echo of ``seq`` in MISSION_CURRENT is
        what ground stations take as one (GCS_MAVLINK::handle_mission_set_current)."""
        if not self.host.set_current(seq):
            return []
        return [Reply(link, peer, "MISSION_CURRENT", MISSION, seq)]

    # ---------------------------------------------------------------- timers
    def update(self, now_s: float) -> list[Out]:
        out: list[Out] = []
        for mtype, state in self._state.items():
            up = state.upload
            if up is None:
                continue
            if now_s - up.last_receive_s > UPLOAD_TIMEOUT_S:
                state.upload = None
                out.append(Text(mavlink.MAV_SEVERITY_WARNING, _TIMEOUT_TEXT[mtype], up.link))
                out.append(self._ack(up.link, up.peer, mtype, mavlink.MAV_MISSION_OPERATION_CANCELLED))
            elif now_s - up.last_request_s > RESEND_REQUEST_S:
                out.append(self._request(up, mtype, now_s))
        return out


def _fence_polygons_ok(items: Sequence[MissionItem]) -> bool:
    """Polygon vertices come in runs of their stated count (param1), as AC_PolyFence_loader needs."""
    i = 0
    vertex = (
        mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
        mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
    )
    while i < len(items):
        item = items[i]
        if item.command in vertex:
            n = int(item.param1)
            if n < 3 or i + n > len(items):
                return False
            run = items[i : i + n]
            if any(v.command != item.command or int(v.param1) != n for v in run):
                return False
            i += n
        else:
            i += 1
    return True
