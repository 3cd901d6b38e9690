"""Coordination bus: agents' coordination states over Zenoh, with seeded loss and delay at the receiver.

One ``CoordinationBus`` is one Zenoh session (one per process). It hosts any number of agents
(``bus.agent(vehicle_id)``): all agents inside the ground station process, or one agent per process as on a
vehicle's companion computer; both run the same code. Agents of one session hand their states (and frame
markers) to each other in-process, as the same bytes and through the same link model; Zenoh carries them
to other sessions only (publishers with ``allowed_destination=REMOTE``), so nothing is delivered twice.

Key expressions (docs/architecture.md): ``coopsim/<mission>/<vehicle>/state`` (CoordState, see state.py),
``coopsim/<mission>/<vehicle>/alive`` (liveliness token, one per agent), ``coopsim/<mission>/events`` (JSON),
``coopsim/<mission>/<vehicle>/frame`` (frame markers, below).

Frame markers. With event-triggered broadcasting a frame may pass without a state, so a lockstep receiver
cannot tell "not sent" from "still on its way". Each agent then also publishes a marker per frame (frame
number, seq of the last state it sent): simulation plumbing, not subject to the link model and not
counted as coordination traffic. ``wait_for(..., frames=True)`` waits for the marker and for the state
the marker says was sent this frame (unless the link model drops it).

The link model (netmodel.py) is applied on the RECEIVING side, per directed link sender -> receiver agent:
each arriving state is kept or dropped by the link's seeded draw for its seq, and becomes visible when the
receiver's SIMULATION time reaches ``state.sim_time_s + delay``. Because a drop is a function of
(seed, link, seq) alone, ``Agent.wait_for`` waits only for the states the model delivers; this is how a
lockstep ground station gets identical numbers run after run.

Defaults are the embedded set-up: peer mode, explicit endpoints, multicast and gossip scouting off, shared
memory off. Peers do not forward for other peers when gossip is off, so several agent processes either
connect to each other (full mesh), or run ``mode="client"`` against one peer/router that they all connect to.

Threads: two daemon threads drain FIFO subscribers (data, liveliness). No Python callback is handed to
Zenoh, so no Zenoh thread holds up the interpreter at exit (docs/reference/zenoh-and-rerun.md pitfall 1), and
an atexit hook closes any bus left open: otherwise a drain thread woken during interpreter finalisation
aborts the process.

Longer than ~500 lines because :class:`Agent` and :class:`CoordinationBus` share one lock, the pending
queues and the link model's counters; apart, those internals would have to cross a module boundary.
"""

from __future__ import annotations

import atexit
import json
import math
import struct
import threading
import time
import weakref
from collections import deque
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import zenoh

from groundstation.coordination.netmodel import LinkCounters, LinkModel, NetModel
from groundstation.coordination.security import BusSecurity
from groundstation.coordination.state import CoordState, CoordStateError, check_key_chunk, decode, encode

EVENT_SCHEMA = 1
_MODES = ("peer", "client", "router")
_STATE_ENCODING = zenoh.Encoding.APPLICATION_OCTET_STREAM.with_schema("coopsim-coordstate-2")
_FRAME_ENCODING = zenoh.Encoding.APPLICATION_OCTET_STREAM.with_schema("coopsim-frame-1")
_FRAME = struct.Struct("<2sBII")  # magic "CF", schema 1, frame seq, seq of the last state sent
_FRAME_MAGIC = b"CF"
_NO_STATE = 2**32 - 1
# Sim times are sums of control periods: a state due at exactly the receiver's time must count as visible
# even when t_send + delay rounds a few ulps above it.
_VISIBLE_EPS_S = 1e-9


_open_buses: weakref.WeakSet[CoordinationBus] = weakref.WeakSet()


@atexit.register
def _close_open_buses() -> None:
    for bus in list(_open_buses):
        bus.close()


class BusError(RuntimeError):
    """The bus cannot be set up or used as asked; the message says what to change."""


def state_key(mission: str, vehicle_id: str) -> str:
    return f"coopsim/{mission}/{vehicle_id}/state"


def alive_key(mission: str, vehicle_id: str) -> str:
    return f"coopsim/{mission}/{vehicle_id}/alive"


def events_key(mission: str) -> str:
    return f"coopsim/{mission}/events"


def frame_key(mission: str, vehicle_id: str) -> str:
    return f"coopsim/{mission}/{vehicle_id}/frame"


@dataclass(frozen=True)
class BusConfig:
    """Transport and link-model settings of one process's bus.

    listen/connect: Zenoh endpoints such as ``tcp/127.0.0.1:7447``. lease_ms: transport lease; a peer whose
    process hangs leaves ``alive()`` within about this time (a killed one at once, its TCP link closes).
    link/links/seed: the default link model, per-(sender, receiver) overrides, and the seed of every draw;
    outages: per (sender, receiver), inclusive seq ranges in which every state is lost.
    """

    mission: str
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    mode: str = "peer"
    seed: int = 0
    link: LinkModel = field(default_factory=LinkModel)
    links: Mapping[tuple[str, str], LinkModel] = field(default_factory=dict)
    outages: Mapping[tuple[str, str], tuple[tuple[int, int], ...]] = field(default_factory=dict)
    lease_ms: int = 2000
    gossip: bool = False
    events_kept: int = 1000
    # The mission's vehicle ids: states, frame markers and liveliness tokens of any other id are
    # rejected (and counted per sender) instead of believed. Empty: every id is accepted.
    vehicles: tuple[str, ...] = ()
    # TLS, credentials (coordination/security.py); None: plain TCP, no authentication.
    security: BusSecurity | None = None

    def __post_init__(self) -> None:
        check_key_chunk("BusConfig.mission", self.mission)
        for name in ("listen", "connect"):
            value = getattr(self, name)
            if isinstance(value, str) or not all(isinstance(e, str) and "/" in e for e in value):
                raise BusError(
                    f"BusConfig.{name} must be a list of Zenoh endpoints like 'tcp/127.0.0.1:7447', "
                    f"got {value!r}"
                )
            object.__setattr__(self, name, tuple(value))
        object.__setattr__(self, "vehicles", tuple(self.vehicles))
        if self.mode not in _MODES:
            raise BusError(f"BusConfig.mode must be one of {_MODES}, got {self.mode!r}")
        if isinstance(self.lease_ms, bool) or not isinstance(self.lease_ms, int) or self.lease_ms < 100:
            raise BusError(f"BusConfig.lease_ms must be an int >= 100 (milliseconds), got {self.lease_ms!r}")
        kept = self.events_kept
        if isinstance(kept, bool) or not isinstance(kept, int) or kept < 1:
            raise BusError(f"BusConfig.events_kept must be an int >= 1, got {self.events_kept!r}")
        if self.security is not None and not isinstance(self.security, BusSecurity):
            raise BusError(f"BusConfig.security must be a BusSecurity, got {type(self.security).__name__}")
        if self.mode == "client" and not self.connect:
            raise BusError("BusConfig.mode 'client' needs at least one connect endpoint (a peer or router)")

    def zenoh_config(self) -> zenoh.Config:
        return zenoh_config(
            session_settings(self.mode, self.gossip, self.lease_ms, self.listen, self.connect, self.security)
        )


def session_settings(
    mode: str,
    gossip: bool,
    lease_ms: int,
    listen: Sequence[str],
    connect: Sequence[str],
    security: BusSecurity | None,
) -> list[tuple[str, Any]]:
    """The Zenoh settings every session of ours has (peer, client or router): no multicast scouting, no
    shared memory, the lease, the endpoints, a reconnect that finds a restarted router again, security."""
    settings: list[tuple[str, Any]] = [
        ("mode", mode),
        ("scouting/multicast/enabled", False),
        ("scouting/gossip/enabled", gossip),
        ("transport/shared_memory/enabled", False),
        ("transport/link/tx/lease", lease_ms),
        ("listen/endpoints", list(listen)),
        ("connect/endpoints", list(connect)),
        ("connect/retry", {"period_init_ms": 100, "period_max_ms": 1000, "period_increase_factor": 2}),
    ]
    if security is not None:
        settings += security.zenoh_settings()
    return settings


def zenoh_config(settings: list[tuple[str, Any]]) -> zenoh.Config:
    c = zenoh.Config()
    for key, value in settings:
        c.insert_json5(key, json.dumps(value))
    return c


@dataclass(frozen=True)
class BusCounters:
    published: int
    states_received: int
    states_rejected: int
    events_received: int
    events_rejected: int
    recent_rejects: tuple[str, ...]  # reasons of the last rejected payloads (states and events), oldest first
    links: dict[tuple[str, str], LinkCounters]
    rejected_by: dict[tuple[str, str], int] = field(default_factory=dict)  # (sender, reason) -> count
    unknown_vehicles: tuple[str, ...] = ()  # liveliness tokens of ids not in the mission


class _Pending:
    __slots__ = ("visible_at_s", "state")

    def __init__(self, visible_at_s: float, state: CoordState) -> None:
        self.visible_at_s = visible_at_s
        self.state = state


class Agent:
    """One vehicle's end of the bus: publishes its state, hears its neighbours through the link model.

    Created by ``CoordinationBus.agent``. Not thread-safe on its own; the bus lock guards shared data.
    """

    def __init__(self, bus: CoordinationBus, vehicle_id: str, neighbours: Iterable[str] | None) -> None:
        self.bus = bus
        self.vehicle_id = vehicle_id
        self.neighbours = None if neighbours is None else frozenset(neighbours)
        self.now_s = -math.inf  # receiver sim time: the latest published or given
        self._current: dict[str, tuple[CoordState, float]] = {}
        self._pending: dict[str, list[_Pending]] = {}
        session = bus._session
        self._publisher = session.declare_publisher(
            state_key(bus.config.mission, vehicle_id),
            encoding=_STATE_ENCODING,
            reliability=zenoh.Reliability.RELIABLE,
            congestion_control=zenoh.CongestionControl.BLOCK,  # a full queue must not drop: lockstep waits
            express=True,  # one write per state: latency matters more than throughput here
            # Other sessions only: the agents of this one get the same bytes in-process (publish).
            allowed_destination=zenoh.Locality.REMOTE,
        )
        self._frame_publisher: zenoh.Publisher | None = None  # declared on the first marker
        self._token: zenoh.LivelinessToken | None = None
        self._closed = False
        self.published = 0  # states this agent sent

    def _announce(self) -> None:
        """Declare the liveliness token: only once the bus routes arrivals to this agent, since peers may
        start sending the moment they see it."""
        key = alive_key(self.bus.config.mission, self.vehicle_id)
        self._token = self.bus._session.liveliness().declare_token(key)

    def hears(self, sender: str) -> bool:
        return sender != self.vehicle_id and (self.neighbours is None or sender in self.neighbours)

    def publish(self, state: CoordState) -> None:
        """Broadcast this vehicle's state; its sim_time_s also advances this agent's receiver clock."""
        if not isinstance(state, CoordState):
            raise TypeError(f"publish takes a CoordState, got {type(state).__name__}")
        if state.vehicle_id != self.vehicle_id:
            raise BusError(
                f"agent {self.vehicle_id!r} cannot publish a state of vehicle {state.vehicle_id!r}; "
                f"use bus.agent({state.vehicle_id!r})"
            )
        if self._closed:
            raise BusError(f"agent {self.vehicle_id!r} is closed")
        self.advance_to(state.sim_time_s)
        payload = encode(state)
        self._publisher.put(payload)
        # The agents of this session take the very bytes a remote one gets, without a round trip through
        # Zenoh's routing and the drain thread (issue 12: ~1.5 ms a put profiled, on the lockstep path).
        self.bus._on_state(self.vehicle_id, payload)
        self.published += 1
        with self.bus._cond:
            self.bus._published += 1

    def publish_frame(self, seq: int, last_state_seq: int | None) -> None:
        """The frame marker of frame ``seq``: the seq of the last state sent so far (None: none yet)."""
        if self._closed:
            raise BusError(f"agent {self.vehicle_id!r} is closed")
        if self._frame_publisher is None:
            self._frame_publisher = self.bus._session.declare_publisher(
                frame_key(self.bus.config.mission, self.vehicle_id),
                encoding=_FRAME_ENCODING,
                reliability=zenoh.Reliability.RELIABLE,
                congestion_control=zenoh.CongestionControl.BLOCK,
                express=True,
                allowed_destination=zenoh.Locality.REMOTE,  # this session's agents: in-process, below
            )
        last = _NO_STATE if last_state_seq is None else last_state_seq
        payload = _FRAME.pack(_FRAME_MAGIC, 1, seq, last)
        self._frame_publisher.put(payload)
        self.bus._on_frame(self.vehicle_id, payload)

    def advance_to(self, sim_time_s: float) -> None:
        """Move this receiver's sim clock forward (never back)."""
        if sim_time_s > self.now_s:
            self.now_s = sim_time_s

    def _accept(self, sender: str, state: CoordState) -> None:
        """Called with the bus lock held, for every state from a sender this agent hears."""
        fate = self.bus._net.link(sender, self.vehicle_id).transmit(state.seq)
        if fate.delivered:
            self._pending.setdefault(sender, []).append(_Pending(state.sim_time_s + fate.delay_s, state))

    def _forget(self, sender: str) -> None:
        self._current.pop(sender, None)
        self._pending.pop(sender, None)

    def neighbour_states(self, sim_time_s: float | None = None) -> dict[str, tuple[CoordState, float]]:
        """Latest delivered state per neighbour visible at ``sim_time_s`` (default: this agent's clock).

        Value: (state, visible_at_s) with visible_at_s = sender's sim time + link delay. "Latest" is by seq,
        so a jittered older state that surfaces late never replaces a newer one.
        """
        if sim_time_s is not None:
            self.advance_to(sim_time_s)
        now = self.now_s + _VISIBLE_EPS_S
        with self.bus._cond:
            for sender, queue in self._pending.items():
                if not queue:
                    continue
                keep: list[_Pending] = []
                for item in queue:
                    if item.visible_at_s <= now:
                        cur = self._current.get(sender)
                        if cur is None or item.state.seq > cur[0].seq:
                            self._current[sender] = (item.state, item.visible_at_s)
                    else:
                        keep.append(item)
                self._pending[sender] = keep
            return dict(self._current)

    def missing(
        self,
        vehicle_ids: Iterable[str],
        seq: int | None = None,
        sim_time_s: float | None = None,
        frames: bool = False,
    ) -> set[str]:
        """Neighbours whose state of period ``seq`` (or sim time) has not arrived and is not a model drop;
        ``frames``: whose frame marker ``seq`` (and the state it announces) has not."""
        if (seq is None) == (sim_time_s is None):
            raise BusError("give exactly one of seq= or sim_time_s= to wait for")
        with self.bus._cond:
            return self._missing_locked(list(vehicle_ids), seq, sim_time_s, frames)

    def _missing_locked(
        self, vehicle_ids: list[str], seq: int | None, sim_time_s: float | None, frames: bool = False
    ) -> set[str]:
        bus = self.bus
        out = set()
        for v in vehicle_ids:
            if v == self.vehicle_id:
                continue
            last = bus._last_arrival.get(v)
            if frames and seq is not None:
                marker = bus._last_frame.get(v)
                if marker is None or marker[0] < seq:
                    out.add(v)
                elif marker[1] == seq and not (last is not None and last.seq >= seq):
                    if not (self.hears(v) and bus._net.link(v, self.vehicle_id).lost(seq)):
                        out.add(v)  # announced, not a drop, not here yet
                continue
            if seq is not None:
                if last is not None and last.seq >= seq:
                    continue
                if self.hears(v) and bus._net.link(v, self.vehicle_id).lost(seq):
                    continue  # the model drops it anyway: the sender's process need not be heard
            elif last is not None and last.sim_time_s >= sim_time_s:
                continue
            out.add(v)
        return out

    def wait_for(
        self,
        vehicle_ids: Iterable[str],
        seq: int | None = None,
        sim_time_s: float | None = None,
        timeout_s: float = 1.0,
        frames: bool = False,
    ) -> bool:
        """Block until every listed neighbour's state with seq >= ``seq`` (or sim time >= ``sim_time_s``) has
        arrived, skipping the ones the link model drops (seq mode only); with ``frames``, until its frame
        marker ``seq`` has and the state that marker announces for this frame (event-triggered sending).
        True if all came within ``timeout_s`` (wall seconds); False on timeout: ``missing()`` then names the
        late ones.
        """
        if (seq is None) == (sim_time_s is None):
            raise BusError("give exactly one of seq= or sim_time_s= to wait for")
        if not (timeout_s >= 0.0 and math.isfinite(timeout_s)):
            raise BusError(f"timeout_s must be a finite number of seconds >= 0, got {timeout_s!r}")
        ids = list(vehicle_ids)
        deadline = time.monotonic() + timeout_s
        with self.bus._cond:
            while self._missing_locked(ids, seq, sim_time_s, frames):
                remaining = deadline - time.monotonic()
                if remaining <= 0.0 or self.bus._closed:
                    return False
                self.bus._cond.wait(remaining)
            return True

    def counters(self) -> dict[tuple[str, str], LinkCounters]:
        """Counters of the links into this agent."""
        with self.bus._cond:
            return {p: c for p, c in self.bus._net.counters().items() if p[1] == self.vehicle_id}

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            if self._token is not None:
                self._token.undeclare()
            self._publisher.undeclare()
            if self._frame_publisher is not None:
                self._frame_publisher.undeclare()
        except zenoh.ZError:
            pass  # the session is already closed: its declarations went with it
        with self.bus._cond:
            self.bus._agents.pop(self.vehicle_id, None)


class CoordinationBus:
    """One Zenoh session carrying coordination states, presence and events of one mission."""

    def __init__(self, config: BusConfig, agents: Iterable[str] = ()) -> None:
        if not isinstance(config, BusConfig):
            raise TypeError(f"CoordinationBus takes a BusConfig, got {type(config).__name__}")
        self.config = config
        self._net = NetModel(config.seed, config.link, config.links, config.outages)
        self._cond = threading.Condition()
        self._agents: dict[str, Agent] = {}
        self._alive: set[str] = set()
        self._last_arrival: dict[str, CoordState] = {}
        self._last_frame: dict[str, tuple[int, int]] = {}  # sender -> (frame seq, last state seq)
        self._events: deque[dict[str, Any]] = deque(maxlen=config.events_kept)
        self._published = 0
        self._states_received = 0
        self._states_rejected = 0
        self._events_received = 0
        self._events_rejected = 0
        self._rejects: deque[str] = deque(maxlen=16)
        # (sender, reason) -> count; bounded: a flood of distinct forged ids lands in one "(other)" row.
        self._rejected_by: dict[tuple[str, str], int] = {}
        self._unknown_alive: set[str] = set()
        self._known = frozenset(config.vehicles)
        self._closed = False
        try:
            self._session = zenoh.open(config.zenoh_config())
        except zenoh.ZError as exc:
            if config.mode == "client":
                raise BusError(
                    f"no router or peer at {', '.join(config.connect)} accepted this session (none is "
                    "listening there, or it refused these credentials): start one there (groundstation "
                    "router --listen ...) or check --bus-connect and --bus-credentials"
                ) from None
            raise BusError(
                f"cannot open the Zenoh session (listen={config.listen}, connect={config.connect}): {exc}"
            ) from None
        try:
            m = config.mission
            self._data_sub = self._session.declare_subscriber(
                f"coopsim/{m}/**", zenoh.handlers.FifoChannel(4096)
            )
            self._alive_sub = self._session.liveliness().declare_subscriber(
                f"coopsim/{m}/*/alive", zenoh.handlers.FifoChannel(256), history=True
            )
            self._events_pub = self._session.declare_publisher(
                events_key(m),
                encoding=zenoh.Encoding.APPLICATION_JSON,
                reliability=zenoh.Reliability.RELIABLE,
            )
            # Drain threads block in Handler.recv(); undeclaring a subscriber wakes them with an error.
            self._threads = [
                threading.Thread(
                    target=self._drain_data,
                    args=(self._data_sub.handler,),
                    daemon=True,
                    name=f"coopsim-bus-data-{m}",
                ),
                threading.Thread(
                    target=self._drain_alive,
                    args=(self._alive_sub.handler,),
                    daemon=True,
                    name=f"coopsim-bus-alive-{m}",
                ),
            ]
            for th in self._threads:
                th.start()
            _open_buses.add(self)
            for vehicle_id in agents:
                self.agent(vehicle_id)
        except BaseException:
            self.close()
            raise

    # -- agents -------------------------------------------------------------------------------------

    def agent(self, vehicle_id: str, neighbours: Iterable[str] | None = None) -> Agent:
        """The agent of ``vehicle_id`` (created and announced alive on first call). ``neighbours``: the ids it
        hears (its N_i); None hears every vehicle of the mission."""
        check_key_chunk("vehicle_id", vehicle_id)
        if self._closed:
            raise BusError("the bus is closed")
        with self._cond:
            existing = self._agents.get(vehicle_id)
        if existing is not None:
            if neighbours is not None and existing.neighbours != frozenset(neighbours):
                raise BusError(
                    f"agent {vehicle_id!r} already exists with neighbours {sorted(existing.neighbours or [])}"
                )
            return existing
        a = Agent(self, vehicle_id, neighbours)
        with self._cond:
            self._agents[vehicle_id] = a
            # States that reached this process before the agent existed: its neighbours' latest.
            for sender, state in self._last_arrival.items():
                if a.hears(sender):
                    a._accept(sender, state)
        a._announce()
        return a

    # -- receive side (drain threads) ---------------------------------------------------------------

    _REJECT_ROWS = 64

    def _reject_state(self, reason: str, sender: str = "?") -> None:
        with self._cond:
            self._states_rejected += 1
            self._rejects.append(f"{sender}: {reason}")
            key = (sender, reason)
            if key not in self._rejected_by and len(self._rejected_by) >= self._REJECT_ROWS:
                key = ("(other)", "more senders or reasons than the table keeps")
            self._rejected_by[key] = self._rejected_by.get(key, 0) + 1

    def _stranger(self, vehicle_id: str) -> bool:
        return bool(self._known) and vehicle_id not in self._known

    def _drain_data(self, handler: zenoh.Handler) -> None:
        prefix = f"coopsim/{self.config.mission}/"
        ev_key = events_key(self.config.mission)
        while True:
            try:
                sample = handler.recv()
            except zenoh.ZError:
                return  # subscriber undeclared or session closed
            try:
                key = str(sample.key_expr)
                if key == ev_key:
                    self._on_event(sample.payload.to_bytes())
                elif key.endswith("/state") and key.startswith(prefix):
                    self._on_state(key[len(prefix) : -len("/state")], sample.payload.to_bytes())
                elif key.endswith("/frame") and key.startswith(prefix):
                    self._on_frame(key[len(prefix) : -len("/frame")], sample.payload.to_bytes())
            except Exception as exc:  # noqa: BLE001 - one bad sample must never stop the bus
                self._reject_state(f"{type(exc).__name__}: {exc}")

    def _on_state(self, key_vehicle: str, payload: bytes) -> None:
        if self._stranger(key_vehicle):
            self._reject_state(f"not a vehicle of mission {self.config.mission!r}", key_vehicle)
            return
        try:
            state = decode(payload)
        except CoordStateError as exc:
            self._reject_state(str(exc), key_vehicle)
            return
        if state.vehicle_id != key_vehicle:
            self._reject_state(f"a state of {state.vehicle_id!r} on the key of {key_vehicle!r}", key_vehicle)
            return
        sender = state.vehicle_id
        with self._cond:
            self._states_received += 1
            last = self._last_arrival.get(sender)
            restarted = last is not None and state.seq < last.seq
            self._last_arrival[sender] = state
            for a in self._agents.values():
                if a.hears(sender):
                    if restarted:
                        a._forget(sender)  # the sender started over: its old states are no longer "latest"
                    a._accept(sender, state)
            self._cond.notify_all()

    def _on_frame(self, sender: str, payload: bytes) -> None:
        if self._stranger(sender):
            self._reject_state(f"frame marker: not a vehicle of mission {self.config.mission!r}", sender)
            return
        if len(payload) != _FRAME.size:
            self._reject_state(f"frame marker of {len(payload)} bytes, expected {_FRAME.size}", sender)
            return
        magic, schema, seq, last = _FRAME.unpack(payload)
        if magic != _FRAME_MAGIC or schema != 1:
            self._reject_state("not a schema-1 frame marker", sender)
            return
        with self._cond:
            prev = self._last_frame.get(sender)
            if prev is None or seq >= prev[0] or seq == 0:
                self._last_frame[sender] = (seq, last)
            self._cond.notify_all()

    def _on_event(self, payload: bytes) -> None:
        try:
            event = json.loads(payload)
            ok = isinstance(event, dict) and event.get("schema") == EVENT_SCHEMA
        except (ValueError, UnicodeDecodeError):
            ok = False
        with self._cond:
            if ok:
                self._events_received += 1
                self._events.append(event)
            else:
                self._events_rejected += 1
                self._rejects.append(f"event payload is not a JSON object with schema {EVENT_SCHEMA}")

    def _drain_alive(self, handler: zenoh.Handler) -> None:
        prefix = f"coopsim/{self.config.mission}/"
        while True:
            try:
                sample = handler.recv()
            except zenoh.ZError:
                return
            key = str(sample.key_expr)
            vehicle_id = key[len(prefix) : -len("/alive")]
            with self._cond:
                if self._stranger(vehicle_id):
                    # A token for an id the mission does not have: never a neighbour to wait for.
                    if sample.kind == zenoh.SampleKind.PUT and len(self._unknown_alive) < self._REJECT_ROWS:
                        self._unknown_alive.add(vehicle_id)
                    continue
                if sample.kind == zenoh.SampleKind.PUT:
                    self._alive.add(vehicle_id)
                else:
                    self._alive.discard(vehicle_id)
                self._cond.notify_all()

    # -- public queries -----------------------------------------------------------------------------

    def alive(self) -> set[str]:
        """Vehicles of this mission whose liveliness token is up (local agents included)."""
        with self._cond:
            return set(self._alive)

    def wait_alive(self, vehicle_ids: Iterable[str], timeout_s: float = 5.0, present: bool = True) -> bool:
        """Block until all ``vehicle_ids`` are alive (or, with present=False, all gone); False on timeout."""
        ids = set(vehicle_ids)
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while not (ids <= self._alive if present else not ids & self._alive):
                remaining = deadline - time.monotonic()
                if remaining <= 0.0 or self._closed:
                    return False
                self._cond.wait(remaining)
            return True

    def latest_states(self) -> dict[str, CoordState]:
        """Last state that reached this process from each vehicle, before any link model (observer view)."""
        with self._cond:
            return dict(self._last_arrival)

    def publish_event(self, event: Mapping[str, Any]) -> None:
        """Send a JSON event to every bus of the mission (this one included). Adds ``schema``."""
        if not isinstance(event, Mapping):
            raise TypeError(f"publish_event takes a mapping, got {type(event).__name__}")
        if self._closed:
            raise BusError("the bus is closed")
        body = {"schema": EVENT_SCHEMA, **event}
        try:
            payload = json.dumps(body, allow_nan=False, separators=(",", ":"))
        except (TypeError, ValueError) as exc:
            raise BusError(f"event is not JSON-serialisable with finite numbers: {exc}") from None
        self._events_pub.put(payload)

    def events(self) -> list[dict[str, Any]]:
        """Events received since the last call (oldest first; at most ``events_kept`` are held)."""
        with self._cond:
            out = list(self._events)
            self._events.clear()
            return out

    def counters(self) -> BusCounters:
        with self._cond:
            return BusCounters(
                published=self._published,
                states_received=self._states_received,
                states_rejected=self._states_rejected,
                events_received=self._events_received,
                events_rejected=self._events_rejected,
                recent_rejects=tuple(self._rejects),
                links=self._net.counters(),
                rejected_by=dict(self._rejected_by),
                unknown_vehicles=tuple(sorted(self._unknown_alive)),
            )

    def rejections(self) -> tuple[dict[tuple[str, str], int], tuple[str, ...]]:
        """Rejected states per (sender, reason) and unknown liveliness tokens so far (cheap: no link
        counters)."""
        with self._cond:
            return dict(self._rejected_by), tuple(sorted(self._unknown_alive))

    # -- lifetime -----------------------------------------------------------------------------------

    def close(self) -> None:
        """Undeclare everything and close the session (idempotent)."""
        if self._closed:
            return
        with self._cond:
            self._closed = True
            agents = list(self._agents.values())
            self._cond.notify_all()
        _open_buses.discard(self)
        for a in agents:
            a.close()
        for name in ("_data_sub", "_alive_sub", "_events_pub"):
            entity = getattr(self, name, None)
            if entity is not None:
                try:
                    entity.undeclare()
                except zenoh.ZError:
                    pass
        session = getattr(self, "_session", None)
        if session is not None:
            session.close()
        for th in getattr(self, "_threads", []):
            th.join(timeout=1.0)

    def __enter__(self) -> CoordinationBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
