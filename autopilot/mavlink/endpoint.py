"""MavlinkEndpoint: serves one firmware over MAVLink 2 (the vehicle side).

It owns the sockets (a TCP server and UDP "out" links, see ``links.py``), parses what arrives,
routes it between links as ArduPilot does (``routing.py``) and dispatches it to handlers by
message type (one module per microservice: ``control.py`` commands and pilot input, ``params.py``,
``missions.py``, ``ftp.py``), sends the telemetry streams as they fall due on simulation time
(``streams.py``), builds each message once per tick for all links (``messages.py``) and writes the
tlog. Every handler is wrapped: a malformed or hostile packet is counted and dropped, never fatal
(``handler_errors`` counts what a handler raised; the fuzz test holds it at zero). Signing is one
state for the whole vehicle (``signing.py``).
"""

from __future__ import annotations

import selectors
import socket
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.firmware.base import Firmware
from autopilot.mavlink import missions
from autopilot.mavlink.control import CONTROL_HANDLERS
from autopilot.mavlink.ftp import FtpServer
from autopilot.mavlink.guards import EndpointError, bind_failure, report
from autopilot.mavlink.links import Link, TcpLink, Tlog, UdpLink
from autopilot.mavlink.messages import TelemetryMessages
from autopilot.mavlink.params import PARAM_HANDLERS
from autopilot.mavlink.routing import Router
from autopilot.mavlink.signing import VehicleSigning
from autopilot.mavlink.streams import DATA_STREAM_GROUPS, STREAM_GROUPS
from autopilot.storage import StorageError

_DIALECT = mavlink.mavlink_map


@dataclass(frozen=True)
class EndpointConfig:
    sysid: int = 1
    compid: int = 1
    tcp_host: str = "127.0.0.1"
    tcp_port: int | None = 5760  # None = no TCP server
    udp_out: tuple[tuple[str, int], ...] = (("127.0.0.1", 14550), ("127.0.0.1", 14551))
    signing_key: bytes | None = None
    tlog_path: str | None = None
    lockstep: bool = False


class MavlinkEndpoint:
    """Serves ``firmware`` over MAVLink. The runner calls ``poll`` (receive + dispatch),
    ``tick(now_s)`` after physics steps (streams due) and, in lockstep, ``end_frame(now_s)``;
    ``on_setpoint`` is called after every SET_POSITION_TARGET_* (the lockstep clock's tick).
    ``actuator_outputs`` gives what the actuators deliver (SERVO_OUTPUT_RAW, VFR_HUD throttle);
    without it the firmware's commands are reported. ``on_reboot`` restarts the firmware after a
    PREFLIGHT_REBOOT_SHUTDOWN (the runner builds a new one and hands it to ``replace_firmware``)."""

    def __init__(
        self,
        firmware: Firmware,
        config: EndpointConfig,
        on_setpoint: Callable[[], None] | None = None,
        actuator_outputs: Callable[[], Sequence[float]] | None = None,
        on_reboot: Callable[[], None] | None = None,
    ) -> None:
        self.fw = firmware
        self.config = config
        self.on_setpoint = on_setpoint
        self.on_reboot = on_reboot
        self.sysid = config.sysid
        self.compid = config.compid
        self.links: list[Link] = []
        self.selector = selectors.DefaultSelector()
        self.server: socket.socket | None = None
        self.tcp_port: int | None = None
        # One key, timestamp and stream table for every link; raises StorageError on a bad section.
        self.signing = VehicleSigning(config.signing_key, firmware.store)
        self._watched: dict[int, Callable[[], None]] = {}
        self.now_s = 0.0
        self.start_unix_s = time.time()
        self._next_link_id = 0
        self._cache: dict[str, Any] = {}
        self.messages = TelemetryMessages(firmware, config.sysid, self.start_unix_s, actuator_outputs)
        self.tlog = Tlog(config.sysid, config.compid)
        self._errors_reported = 0
        self.rx_total = 0
        self.rx_dropped = 0
        self.handler_errors = 0
        self.rx_by_id: dict[int, int] = {}  # messages parsed per dialect id (at most ~300 keys)
        self.rx_unknown = 0  # frames of ids outside the dialect (pymavlink's UNKNOWN_<id>)
        self.last_rx_wall_s = time.monotonic()  # when a MAVLink message last arrived (idle exit)
        self._storage_reported = False
        self.router = Router(config.sysid, config.compid)
        self.ftp = FtpServer()
        self.fw.params.watch("SR", self._stream_param_changed)

    def replace_firmware(self, firmware: Firmware, sysid: int | None = None) -> None:
        """A restarted firmware (PREFLIGHT_REBOOT_SHUTDOWN) takes over the links, which keep their
        sockets but fall back to the SRn_ rates, as after ArduPilot's boot; a SYSID_THISMAV set before
        the reboot takes effect now."""
        self.fw = firmware
        self.messages.fw = firmware
        firmware.params.watch("SR", self._stream_param_changed)
        if sysid is not None and sysid != self.sysid:
            self.sysid = self.messages.sysid = self.router.sysid = sysid
            for link in [*self.links, self.tlog]:
                link.mav.srcSystem = sysid
        for link in self.links:
            link.streams.overrides.clear()
            self._apply_slot_rates(link)
            link.streams.reschedule(self.now_s)
        self._cache.clear()

    # ------------------------------------------------------------------ sockets
    def open(self) -> None:
        c = self.config
        if c.tcp_port is not None:
            srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            # Only lets us reuse a port in TIME_WAIT; another listener on it still fails the bind.
            srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                srv.bind((c.tcp_host, c.tcp_port))
            except OSError as exc:
                srv.close()
                raise EndpointError(bind_failure(c.tcp_host, c.tcp_port, exc)) from None
            srv.listen(8)
            srv.setblocking(False)
            self.server = srv
            self.tcp_port = srv.getsockname()[1]
            self.selector.register(srv, selectors.EVENT_READ, None)
        for i, (host, port) in enumerate(c.udp_out):
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            local = "127.0.0.1" if host.startswith("127.") or host == "localhost" else "0.0.0.0"
            sock.bind((local, 0))
            sock.setblocking(False)
            link = UdpLink(sock, (host, port), min(i + 1, 3), self.sysid, self.compid)
            self._add_link(link)
        if c.tlog_path:
            try:
                self.tlog.open(c.tlog_path, self.signing.for_link(0xFF, False))
            except OSError as exc:
                raise EndpointError(
                    f"--tlog {c.tlog_path}: cannot write it ({exc.strerror}); give a file in a writable "
                    "directory"
                ) from None

    def watch(self, fd: int, callback: Callable[[], None]) -> None:
        """Call ``callback`` from ``poll`` whenever ``fd`` is readable (the SITL's lifeline)."""
        self._watched[fd] = callback
        self.selector.register(fd, selectors.EVENT_READ, None)

    def _add_link(self, link: Link) -> None:
        self._apply_slot_rates(link)
        link.streams.reschedule(self.now_s)
        link.use_signing(self.signing.for_link(self._next_link_id, link.secure))
        self._next_link_id += 1
        self.links.append(link)
        self.selector.register(link.fileno(), selectors.EVENT_READ, link)

    def _apply_slot_rates(self, link: Link) -> None:
        for group in STREAM_GROUPS:
            link.streams.group_hz[group] = self.fw.params.get(f"SR{link.slot}_{group}")

    def _stream_param_changed(self, name: str, value: float) -> None:
        if not (len(name) > 4 and name[2].isdigit() and name[3] == "_"):
            return  # another SR... parameter
        slot, group = int(name[2]), name[4:]
        for link in self.links:
            if link.slot == slot:
                link.streams.group_hz[group] = value
                link.streams.reschedule(self.now_s)

    def close(self) -> None:
        for link in self.links:
            if isinstance(link, TcpLink):
                link.flush()
            link.close()
        self.links.clear()
        if self.server is not None:
            self.server.close()
            self.server = None
        self.selector.close()
        self.tlog.close()
        if self.signing.enabled:
            self._save_signing()

    def _save_signing(self) -> None:
        try:
            self.signing.save()
        except StorageError as exc:
            self._storage_failed(exc)

    def _storage_failed(self, exc: StorageError) -> None:
        # The vehicle flies on without saving, as an autopilot whose storage failed; say so once.
        if not self._storage_reported:
            self._storage_reported = True
            report(f"sitl: cannot save the signing timestamp: {exc}")

    def stats(self) -> dict[str, Any]:
        """What the endpoint counted: messages in, dropped, handler errors, per id, signing."""
        return {
            "rx_messages": self.rx_total,
            "rx_dropped": self.rx_dropped,
            "rx_by_id": {str(k): v for k, v in sorted(self.rx_by_id.items())},
            "rx_unknown_ids": self.rx_unknown,
            "handler_errors": self.handler_errors,
            "forwarded": self.router.forwarded,
            "signing": self.signing.stats(),
        }

    def poll(self, timeout_s: float) -> None:
        """Wait up to ``timeout_s`` for packets and handle all that arrived."""
        try:
            events = self.selector.select(max(0.0, timeout_s))
        except InterruptedError:
            events = []
        for key, _ in events:
            if key.data is None:
                watched = self._watched.get(key.fd)
                if watched is not None:
                    watched()
                else:
                    self._accept()
                continue
            link: Link = key.data
            if link.closed:
                continue
            if not link.receive(lambda data, link=link: self._feed(link, data)):
                self._drop(link)
        missions.update(self)  # the mission protocol's resends and time-outs (wall clock)
        self._flush()
        try:
            self.signing.track()
        except StorageError as exc:
            self._storage_failed(exc)

    def _accept(self) -> None:
        assert self.server is not None
        while True:
            try:
                sock, peer = self.server.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            sock.setblocking(False)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            link = TcpLink(sock, f"{peer[0]}:{peer[1]}", self.sysid, self.compid)
            self._add_link(link)
            # A client connecting sees every stream once at once, even in a paused lockstep.
            # In lockstep LOCAL_POSITION_NED closes frames only, so it is left out of this snapshot.
            self._cache.clear()
            self._tick_link(link, self.now_s, "LOCAL_POSITION_NED" if self.config.lockstep else None)
            self._cache.clear()

    def _drop(self, link: Link) -> None:
        try:
            self.selector.unregister(link.fileno())
        except (KeyError, ValueError, OSError):
            pass
        link.close()
        if link in self.links:
            self.links.remove(link)
        self.router.drop_link(link)

    def flush(self) -> None:
        """Send what the links hold (a multi-vehicle host's loop, after a paced batch of steps)."""
        self._flush()

    def _flush(self) -> None:
        for link in list(self.links):
            if isinstance(link, TcpLink):
                link.flush()
                if link.closed:
                    self._drop(link)
        self.tlog.flush_now_and_then()

    # ------------------------------------------------------------------ receive
    def _feed(self, link: Link, data: bytes) -> None:
        try:
            msgs = link.mav.parse_buffer(data) or []
        except Exception:  # noqa: BLE001 - pymavlink raises many kinds on garbage
            link.rx_errors += 1
            link.mav.buf = bytearray()
            link.mav.buf_index = 0
            return
        by_id = self.rx_by_id
        for msg in msgs:
            self.rx_total += 1
            if msg.get_type() == "BAD_DATA":
                link.rx_errors += 1
                self.rx_dropped += 1
                continue
            link.rx_packets += 1
            self.last_rx_wall_s = time.monotonic()
            msg_id = msg.get_msgId()
            if msg_id in _DIALECT:
                by_id[msg_id] = by_id.get(msg_id, 0) + 1
            else:
                self.rx_unknown += 1  # any of 2^24 ids: a count, never a key
            self.tlog.packet(bytes(msg.get_msgbuf()))
            try:
                self.router.route(link, msg, self.links)
                self._dispatch(link, msg)
            except Exception as exc:  # noqa: BLE001 - nothing a client sends may stop the vehicle
                self.handler_errors += 1
                if self._errors_reported < 20:
                    self._errors_reported += 1
                    report(f"sitl: error handling {msg.get_type()} from {link.name}: {exc!r}")
            self.drain_firmware()

    def for_us(self, msg: Any) -> bool:
        ts = getattr(msg, "target_system", 0)
        tc = getattr(msg, "target_component", 0)
        return ts in (0, self.sysid) and tc in (0, self.compid)

    def _dispatch(self, link: Link, msg: Any) -> None:
        handler = self._handlers.get(msg.get_type())
        if handler is not None:
            handler(self, link, msg)

    def _on_request_data_stream(self, link: Link, msg: Any) -> None:
        if not self.for_us(msg):
            return
        groups = DATA_STREAM_GROUPS.get(msg.req_stream_id)
        if groups is None:
            return
        hz = float(msg.req_message_rate) if msg.start_stop else 0.0
        link.streams.set_group_rates(groups, hz, self.now_s)

    def _on_timesync(self, link: Link, msg: Any) -> None:
        if msg.tc1 != 0:
            return  # a response to someone else's request
        self.reply(link, link.mav.timesync_encode(int(round(self.now_s * 1e9)), msg.ts1))

    def _on_setup_signing(self, link: Link, msg: Any) -> None:
        # As ArduPilot: only on a secure link (the TCP port) may a client install a key.
        if not link.secure or not self.for_us(msg):
            return
        key = bytes(msg.secret_key)
        try:
            self.signing.install(key if any(key) else None, int(msg.initial_timestamp))
        except StorageError as exc:
            self._storage_failed(exc)

    def _on_file_transfer(self, link: Link, msg: Any) -> None:
        if msg.target_system in (0, self.sysid) and msg.target_component in (0, self.compid):
            self.ftp.handle(self, link, msg, time.monotonic())

    _handlers: dict[str, Callable[[MavlinkEndpoint, Link, Any], None]] = {
        **CONTROL_HANDLERS,  # commands, SET_MODE, setpoints, RC input, heartbeats: mavlink/control.py
        **PARAM_HANDLERS,  # PARAM_*: mavlink/params.py
        "REQUEST_DATA_STREAM": _on_request_data_stream,
        "TIMESYNC": _on_timesync,
        "SETUP_SIGNING": _on_setup_signing,
        "FILE_TRANSFER_PROTOCOL": _on_file_transfer,  # mavlink/ftp.py
        **missions.MISSION_HANDLERS,  # MISSION_* and SET_ATTITUDE_TARGET: autopilot.mavlink.missions
    }

    # ------------------------------------------------------------------ send
    def reply(self, link: Link, msg: Any) -> None:
        link.mav.send(msg)
        self.tlog.message(msg)

    def send_banner(self, link: Link) -> None:
        """The firmware's banner (ArduPilot's send_banner, on a parameter download)."""
        for text in self.fw.banner():
            self.reply(link, link.mav.statustext_encode(mavlink.MAV_SEVERITY_INFO, text.encode()[:50]))

    def broadcast(self, build: Callable[[Any], Any]) -> None:
        for link in self.links:
            if not link.closed:
                link.mav.send(build(link.mav))
        self.tlog.message(build(self.tlog.mav))

    def drain_firmware(self) -> None:
        fw = self.fw
        if fw.outbox:
            texts, fw.outbox = fw.outbox, []
            for severity, text in texts:
                payload = text.encode("utf-8", "replace")[:50]
                self.broadcast(lambda mav, s=severity, p=payload: mav.statustext_encode(s, p))
        if fw.events:
            events, fw.events = fw.events, []
            for event in events:
                if event == "mission_current":  # DO_SET_MISSION_CURRENT: report the new item at once
                    self.broadcast(lambda mav: missions.mission_current(mav, fw))
                elif event == "home":
                    self._send_now("HOME_POSITION")
                elif event == "fence_status":  # AC_Fence::record_breach sends FENCE_STATUS at once
                    self._send_now("FENCE_STATUS")
                elif event == "reboot" and self.on_reboot is not None:
                    self.on_reboot()  # after the ACK: the firmware restarts in place
                    return

    def _send_now(self, name: str) -> None:
        """``name`` to every link at once, built from the state right now."""
        self._cache.clear()
        msg = self._build(name)
        if msg is None:
            return
        for link in self.links:
            link.mav.send(msg)
        self.tlog.message(msg)

    def _send(self, link: Link, name: str) -> None:
        """Send stream ``name``, built once per tick for all links (and logged once); a builder
        returning None has nothing to send now (FENCE_STATUS without a fence)."""
        cache = self._cache
        if name in cache:
            msg = cache[name]
        else:
            msg = cache[name] = self._build(name)
            if msg is not None:
                self.tlog.message(msg)
        if msg is not None:
            link.mav.send(msg)

    def send_fresh(self, link: Link, name: str) -> None:
        """Send ``name`` on one link, built from the state right now (a reply to a request)."""
        msg = self._build(name)
        if msg is not None:
            self.reply(link, msg)

    def tick(self, now_s: float, *, skip: str | None = None) -> None:
        """Send every stream that has fallen due by sim time ``now_s`` on every link."""
        self.now_s = now_s
        self._cache.clear()
        missions.update(self)  # MISSION_ITEM_REACHED of the commands completed in the last steps
        self.drain_firmware()
        for link in self.links:
            if not link.closed:
                self._tick_link(link, now_s, skip)

    def _tick_link(self, link: Link, now_s: float, skip: str | None = None) -> None:
        eps = 1e-9
        for name, entry in link.streams.schedule.items():
            interval, due = entry
            if now_s + eps < due:
                continue
            due += interval
            if due <= now_s + eps:
                due = now_s + interval  # fell behind (a long frame): no burst, resume the rate
            entry[1] = due
            if name != skip:
                self._send(link, name)

    def end_frame(self, now_s: float) -> None:
        """Lockstep: the streams due in the frame just run, then always one LOCAL_POSITION_NED."""
        self.tick(now_s, skip="LOCAL_POSITION_NED")
        for link in self.links:
            if not link.closed:
                self._send(link, "LOCAL_POSITION_NED")
        self._flush()

    def send_heartbeat(self) -> None:
        self._cache.clear()
        for link in self.links:
            if not link.closed:
                self._send(link, "HEARTBEAT")
        self._flush()

    # ------------------------------------------------------------------ messages
    def _build(self, name: str) -> Any | None:
        try:
            return self.messages.build(name, self.tlog.mav, self.now_s)
        except Exception as exc:  # noqa: BLE001 - a broken state must not stop the streams
            self.handler_errors += 1
            if self._errors_reported < 20:
                self._errors_reported += 1
                report(f"sitl: cannot build {name}: {exc!r}")
            return self.tlog.mav.heartbeat_encode(
                self.fw.mav_type,
                mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                self.fw.base_mode(),
                self.fw.mode,
                mavlink.MAV_STATE_CRITICAL,
                3,
            )
