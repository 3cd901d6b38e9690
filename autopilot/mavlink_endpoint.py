"""The vehicle's MAVLink 2 endpoint (server side): links, parsing, dispatch, streams, signing, tlog.

Links: a TCP server (every accepted client is its own link, like one ArduPilot serial port per
client) and UDP "out" links that send to a fixed address and also take whatever is sent back to
their socket (what a GCS listening with ``udpin`` does). Each link has its own sequence numbers,
signing state and stream rates (ArduPilot's SRn_ groups, n = the link's slot: TCP clients 0, UDP
out links 1, 2, 3...). Streams are scheduled on simulation time. Every handler is wrapped: a
malformed or hostile packet is counted and dropped, never fatal.

Dialect: ardupilotmega, MAVLink 2 (pymavlink ``dialects.v20``).
"""

from __future__ import annotations

import hashlib
import math
import selectors
import socket
import struct
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, BinaryIO

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.firmware import FORCE_SET, IGNORE_ALL, Firmware
from autopilot.geodetic import ned_to_geodetic

# Stream groups as ArduPilot's SRn_ parameters (mavlink-anchors.md 1.3), plus EXTENDED_SYS_STATE
# (MAVSDK reads landed state from it) and POSITION_TARGET_LOCAL_NED (the guided target echo).
STREAM_GROUPS: dict[str, tuple[str, ...]] = {
    "EXT_STAT": (
        "SYS_STATUS",
        "GPS_RAW_INT",
        "NAV_CONTROLLER_OUTPUT",
        "POSITION_TARGET_LOCAL_NED",
        "EXTENDED_SYS_STATE",
    ),
    "POSITION": ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"),
    "EXTRA1": ("ATTITUDE",),
    "EXTRA2": ("VFR_HUD",),
    "EXTRA3": ("SYSTEM_TIME", "BATTERY_STATUS"),
    "RC_CHAN": ("SERVO_OUTPUT_RAW",),
}
# REQUEST_DATA_STREAM stream ids -> groups (MAV_DATA_STREAM).
DATA_STREAM_GROUPS: dict[int, tuple[str, ...]] = {
    mavlink.MAV_DATA_STREAM_ALL: tuple(STREAM_GROUPS),
    mavlink.MAV_DATA_STREAM_RAW_SENSORS: (),
    mavlink.MAV_DATA_STREAM_EXTENDED_STATUS: ("EXT_STAT",),
    mavlink.MAV_DATA_STREAM_RC_CHANNELS: ("RC_CHAN",),
    mavlink.MAV_DATA_STREAM_RAW_CONTROLLER: (),
    mavlink.MAV_DATA_STREAM_POSITION: ("POSITION",),
    mavlink.MAV_DATA_STREAM_EXTRA1: ("EXTRA1",),
    mavlink.MAV_DATA_STREAM_EXTRA2: ("EXTRA2",),
    mavlink.MAV_DATA_STREAM_EXTRA3: ("EXTRA3",),
}
_GROUP_OF = {name: group for group, names in STREAM_GROUPS.items() for name in names}
HEARTBEAT_INTERVAL_S = 1.0
# Messages a client may request once (REQUEST_MESSAGE) or give an interval (SET_MESSAGE_INTERVAL).
_ON_REQUEST = ("HOME_POSITION", "AUTOPILOT_VERSION", "HEARTBEAT")
_MSG_IDS = {name: getattr(mavlink, f"MAVLINK_MSG_ID_{name}") for name in (*_GROUP_OF, *_ON_REQUEST)}
_MSG_NAMES = {v: k for k, v in _MSG_IDS.items()}

CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
)
FLIGHT_SW_VERSION = (4 << 24) | (5 << 16) | (0 << 8) | mavlink.FIRMWARE_VERSION_TYPE_OFFICIAL
# Unsigned messages accepted on insecure links under signing (ArduPilot GCS_Signing.cpp).
_UNSIGNED_OK = {mavlink.MAVLINK_MSG_ID_RADIO_STATUS, mavlink.MAVLINK_MSG_ID_RADIO}
_TCP_OUT_LIMIT_B = 4 << 20  # a TCP client that stops reading is dropped past this backlog
_SIGNING_EPOCH_S = 1420070400  # 2015-01-01, the signing timestamp's origin (10 us units)


def signing_key_from_text(text: str) -> bytes:
    """The 32-byte signing key: 64 hex digits are the raw key; anything else is a passphrase,
    hashed with SHA-256 as MAVProxy's ``signing setup <passphrase>`` does."""
    text = text.strip()
    if not text:
        raise ValueError("signing key is empty; give a passphrase or 64 hex digits")
    if len(text) == 64:
        try:
            return bytes.fromhex(text)
        except ValueError:
            pass
    return hashlib.sha256(text.encode("utf-8")).digest()


def _signing_timestamp_now() -> int:
    return int((max(time.time(), _SIGNING_EPOCH_S) - _SIGNING_EPOCH_S) * 100_000)


class _Writer:
    """The ``file`` of a pymavlink MAVLink object: hands packed bytes to the link."""

    def __init__(self, link: Link) -> None:
        self.link = link

    def write(self, buf: bytes) -> None:
        self.link.write(buf)


class Link:
    """One MAVLink channel: parser, encoder (own seq and signing), stream schedule, transport."""

    def __init__(self, name: str, slot: int, secure: bool, sysid: int, compid: int) -> None:
        self.name = name
        self.slot = slot
        self.secure = secure  # accepts unsigned packets under signing (the TCP port)
        self.mav = mavlink.MAVLink(_Writer(self), srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        self.group_hz: dict[str, float] = {}
        self.overrides: dict[str, float] = {}  # message -> interval_s; <= 0 = stopped
        self.schedule: dict[str, list[float]] = {}  # message -> [interval_s, next_due_s]
        self.closed = False
        self.rx_packets = 0
        self.rx_errors = 0

    def write(self, buf: bytes) -> None:
        raise NotImplementedError

    def fileno(self) -> int:
        raise NotImplementedError

    def close(self) -> None:
        self.closed = True

    def setup_signing(self, key: bytes | None, link_id: int) -> None:
        s = self.mav.signing
        if key is None:
            s.secret_key, s.sign_outgoing, s.allow_unsigned_callback = None, False, None
            return
        s.secret_key = key
        s.sign_outgoing = True
        s.link_id = link_id & 0xFF
        s.timestamp = max(s.timestamp, _signing_timestamp_now())
        s.allow_unsigned_callback = _accept_all if self.secure else _accept_radio

    def interval_s(self, name: str) -> float:
        """Current interval of stream ``name`` on this link (<= 0 = off)."""
        if name in self.overrides:
            return self.overrides[name]
        if name == "HEARTBEAT":
            return HEARTBEAT_INTERVAL_S
        group = _GROUP_OF.get(name)
        hz = self.group_hz.get(group, 0.0) if group else 0.0
        return 1.0 / hz if hz > 0 else -1.0

    def reschedule(self, now_s: float) -> None:
        names = (
            "HEARTBEAT",
            *_GROUP_OF,
            *[n for n in self.overrides if n not in _GROUP_OF and n != "HEARTBEAT"],
        )
        new: dict[str, list[float]] = {}
        for name in names:
            interval = self.interval_s(name)
            if interval <= 0:
                continue
            old = self.schedule.get(name)
            if old is not None and old[0] == interval:
                new[name] = old
            else:
                new[name] = [interval, now_s]
        self.schedule = new


def _accept_all(mav: Any, msg_id: int) -> bool:
    return True


def _accept_radio(mav: Any, msg_id: int) -> bool:
    return msg_id in _UNSIGNED_OK


class UdpLink(Link):
    def __init__(
        self, sock: socket.socket, addr: tuple[str, int], slot: int, sysid: int, compid: int
    ) -> None:
        super().__init__(f"udp:{addr[0]}:{addr[1]}", slot, False, sysid, compid)
        self.sock = sock
        self.addr = addr

    def fileno(self) -> int:
        return self.sock.fileno()

    def write(self, buf: bytes) -> None:
        try:
            self.sock.sendto(buf, self.addr)
        except OSError:
            pass  # nobody listening yet (ICMP port unreachable) or buffer full: UDP may drop

    def close(self) -> None:
        super().close()
        self.sock.close()


class TcpLink(Link):
    def __init__(self, sock: socket.socket, peer: str, sysid: int, compid: int) -> None:
        super().__init__(f"tcp:{peer}", 0, True, sysid, compid)
        self.sock = sock
        self.out = bytearray()

    def fileno(self) -> int:
        return self.sock.fileno()

    def write(self, buf: bytes) -> None:
        if self.closed:
            return
        self.out += buf
        if len(self.out) > _TCP_OUT_LIMIT_B:
            self.close()

    def flush(self) -> None:
        while self.out and not self.closed:
            try:
                n = self.sock.send(self.out)
            except BlockingIOError:
                return
            except OSError:
                self.close()
                return
            del self.out[:n]

    def close(self) -> None:
        if not self.closed:
            super().close()
            try:
                self.sock.close()
            except OSError:
                pass


@dataclass(frozen=True)
class EndpointConfig:
    sysid: int = 1
    compid: int = 1
    tcp_host: str = "127.0.0.1"
    tcp_port: int | None = 5760  # None = no TCP server
    udp_out: tuple[tuple[str, int], ...] = (("127.0.0.1", 14550), ("127.0.0.1", 14540))
    signing_key: bytes | None = None
    tlog_path: str | None = None
    lockstep: bool = False


class MavlinkEndpoint:
    """Serves ``firmware`` over MAVLink. The runner calls ``poll`` (receive + dispatch),
    ``tick(now_s)`` after physics steps (streams due) and, in lockstep, ``end_frame(now_s)``;
    ``on_setpoint`` is called after every SET_POSITION_TARGET_* (the lockstep clock's tick).
    ``actuator_outputs`` gives what the actuators deliver (SERVO_OUTPUT_RAW, VFR_HUD throttle);
    without it the firmware's commands are reported."""

    def __init__(
        self,
        firmware: Firmware,
        config: EndpointConfig,
        on_setpoint: Callable[[], None] | None = None,
        actuator_outputs: Callable[[], Sequence[float]] | None = None,
    ) -> None:
        self.fw = firmware
        self.config = config
        self.on_setpoint = on_setpoint
        self._actuator_outputs = actuator_outputs
        self.sysid = config.sysid
        self.compid = config.compid
        self.links: list[Link] = []
        self.selector = selectors.DefaultSelector()
        self.server: socket.socket | None = None
        self.tcp_port: int | None = None
        self.signing_key = config.signing_key
        self.now_s = 0.0
        self.start_unix_s = time.time()
        self._next_link_id = 0
        self._cache: dict[str, Any] = {}
        self._log: BinaryIO | None = None
        self._log_mav = mavlink.MAVLink(None, srcSystem=config.sysid, srcComponent=config.compid)
        self._log_flushed = time.monotonic()
        self._errors_reported = 0
        self.rx_total = 0
        self.rx_dropped = 0
        self.handler_errors = 0
        self.fw.params.watch("SR", self._stream_param_changed)

    # ------------------------------------------------------------------ sockets
    def open(self) -> None:
        c = self.config
        if c.tcp_port is not None:
            srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            srv.bind((c.tcp_host, c.tcp_port))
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
            self._log = open(c.tlog_path, "wb")  # noqa: SIM115 - closed in close()
            if self.signing_key is not None:
                self._log_mav.signing.secret_key = self.signing_key
                self._log_mav.signing.sign_outgoing = True
                self._log_mav.signing.timestamp = _signing_timestamp_now()

    def _add_link(self, link: Link) -> None:
        self._apply_slot_rates(link)
        link.reschedule(self.now_s)
        link.setup_signing(self.signing_key, self._next_link_id)
        self._next_link_id += 1
        self.links.append(link)
        self.selector.register(link.fileno(), selectors.EVENT_READ, link)

    def _apply_slot_rates(self, link: Link) -> None:
        for group in STREAM_GROUPS:
            link.group_hz[group] = self.fw.params.get(f"SR{link.slot}_{group}")

    def _stream_param_changed(self, name: str, value: float) -> None:
        slot, group = int(name[2]), name[4:]
        for link in self.links:
            if link.slot == slot:
                link.group_hz[group] = value
                link.reschedule(self.now_s)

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
        if self._log is not None:
            self._log.close()
            self._log = None

    def poll(self, timeout_s: float) -> None:
        """Wait up to ``timeout_s`` for packets and handle all that arrived."""
        try:
            events = self.selector.select(max(0.0, timeout_s))
        except InterruptedError:
            events = []
        for key, _ in events:
            if key.data is None:
                self._accept()
                continue
            link: Link = key.data
            if link.closed:
                continue
            if isinstance(link, UdpLink):
                self._read_udp(link)
            else:
                self._read_tcp(link)  # type: ignore[arg-type]
        self._flush()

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

    def _read_udp(self, link: UdpLink) -> None:
        for _ in range(64):  # bounded so one flooding peer cannot starve the clock
            try:
                data, _addr = link.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return  # ICMP errors from earlier sends surface here; nothing to read
            self._feed(link, data)

    def _read_tcp(self, link: TcpLink) -> None:
        try:
            data = link.sock.recv(65536)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            data = b""
        if not data:
            self._drop(link)
            return
        self._feed(link, data)

    def _drop(self, link: Link) -> None:
        try:
            self.selector.unregister(link.fileno())
        except (KeyError, ValueError, OSError):
            pass
        link.close()
        if link in self.links:
            self.links.remove(link)

    def _flush(self) -> None:
        for link in list(self.links):
            if isinstance(link, TcpLink):
                link.flush()
                if link.closed:
                    self._drop(link)
        if self._log is not None and time.monotonic() - self._log_flushed > 1.0:
            self._log.flush()
            self._log_flushed = time.monotonic()

    # ------------------------------------------------------------------ receive
    def _feed(self, link: Link, data: bytes) -> None:
        try:
            msgs = link.mav.parse_buffer(data) or []
        except Exception:  # noqa: BLE001 - pymavlink raises many kinds on garbage
            link.rx_errors += 1
            link.mav.buf = bytearray()
            link.mav.buf_index = 0
            return
        for msg in msgs:
            self.rx_total += 1
            if msg.get_type() == "BAD_DATA":
                link.rx_errors += 1
                self.rx_dropped += 1
                continue
            link.rx_packets += 1
            self._log_packet(bytes(msg.get_msgbuf()))
            try:
                self._dispatch(link, msg)
            except Exception as exc:  # noqa: BLE001 - nothing a client sends may stop the vehicle
                self.handler_errors += 1
                if self._errors_reported < 20:
                    self._errors_reported += 1
                    print(f"sitl: error handling {msg.get_type()} from {link.name}: {exc!r}", file=sys.stderr)
            self._drain_firmware()

    def _for_us(self, msg: Any) -> bool:
        ts = getattr(msg, "target_system", 0)
        tc = getattr(msg, "target_component", 0)
        return ts in (0, self.sysid) and tc in (0, self.compid)

    def _dispatch(self, link: Link, msg: Any) -> None:
        handler = self._handlers.get(msg.get_type())
        if handler is not None:
            handler(self, link, msg)

    def _on_command_long(self, link: Link, msg: Any) -> None:
        if not self._for_us(msg):
            return
        p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        self._command(link, msg, msg.command, p, None)

    def _on_command_int(self, link: Link, msg: Any) -> None:
        if not self._for_us(msg):
            return
        p = (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z)
        self._command(link, msg, msg.command, p, msg.frame)

    def _command(self, link: Link, msg: Any, cmd: int, p: tuple[float, ...], frame: int | None) -> None:
        after: Callable[[], None] | None = None
        if cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            result = self._set_message_interval(link, p[0], p[1])
        elif cmd == mavlink.MAV_CMD_GET_MESSAGE_INTERVAL:
            result, after = self._get_message_interval(link, p[0])
        elif cmd == mavlink.MAV_CMD_REQUEST_MESSAGE:
            result, after = self._request_message(link, p[0])
        elif cmd == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            result, after = self._request_message(link, float(mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION))
        elif cmd == mavlink.MAV_CMD_GET_HOME_POSITION:
            result, after = self._request_message(link, float(mavlink.MAVLINK_MSG_ID_HOME_POSITION))
        else:
            result = self.fw.command(cmd, p, frame)
        self._reply(
            link, link.mav.command_ack_encode(cmd, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())
        )
        if after is not None:
            after()

    def _set_message_interval(self, link: Link, msg_id: float, interval_us: float) -> int:
        if not (math.isfinite(msg_id) and math.isfinite(interval_us)):
            return mavlink.MAV_RESULT_DENIED
        name = _MSG_NAMES.get(int(msg_id))
        if name is None or name == "AUTOPILOT_VERSION":
            return mavlink.MAV_RESULT_DENIED
        if interval_us == 0:
            link.overrides.pop(name, None)  # back to the default rate
        elif interval_us < 0:
            link.overrides[name] = -1.0
        else:
            link.overrides[name] = max(interval_us * 1e-6, 0.001)
        link.reschedule(self.now_s)
        return mavlink.MAV_RESULT_ACCEPTED

    def _get_message_interval(self, link: Link, msg_id: float) -> tuple[int, Callable[[], None] | None]:
        name = _MSG_NAMES.get(int(msg_id)) if math.isfinite(msg_id) else None
        if name is None:
            return mavlink.MAV_RESULT_DENIED, None
        interval = link.interval_s(name)
        us = int(interval * 1e6) if interval > 0 else -1
        mid = int(msg_id)
        return mavlink.MAV_RESULT_ACCEPTED, lambda: self._reply(
            link, link.mav.message_interval_encode(mid, us)
        )

    def _request_message(self, link: Link, msg_id: float) -> tuple[int, Callable[[], None] | None]:
        name = _MSG_NAMES.get(int(msg_id)) if math.isfinite(msg_id) else None
        if name is None:
            return mavlink.MAV_RESULT_DENIED, None
        return mavlink.MAV_RESULT_ACCEPTED, lambda: self._send_fresh(link, name)

    def _on_set_mode(self, link: Link, msg: Any) -> None:
        if msg.target_system not in (0, self.sysid):
            return
        if msg.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            result = self.fw.set_mode(int(msg.custom_mode))
        else:
            result = mavlink.MAV_RESULT_DENIED
        # ArduPilot answers SET_MODE with a COMMAND_ACK whose command is the message id (11).
        self._reply(
            link,
            link.mav.command_ack_encode(
                mavlink.MAVLINK_MSG_ID_SET_MODE, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
            ),
        )

    def _on_setpoint_local(self, link: Link, msg: Any) -> None:
        if not self._for_us(msg):
            return
        if (msg.type_mask & IGNORE_ALL) != IGNORE_ALL:
            self.fw.setpoint_local(
                msg.coordinate_frame,
                msg.type_mask & ~FORCE_SET,
                (msg.x, msg.y, msg.z),
                (msg.vx, msg.vy, msg.vz),
                msg.yaw,
                msg.yaw_rate,
            )
            self._drain_firmware()
        if self.on_setpoint is not None:
            self.on_setpoint()

    def _on_setpoint_global(self, link: Link, msg: Any) -> None:
        if not self._for_us(msg):
            return
        if (msg.type_mask & IGNORE_ALL) != IGNORE_ALL:
            self.fw.setpoint_global(
                msg.coordinate_frame,
                msg.type_mask & ~FORCE_SET,
                msg.lat_int,
                msg.lon_int,
                msg.alt,
                (msg.vx, msg.vy, msg.vz),
                msg.yaw,
                msg.yaw_rate,
            )
            self._drain_firmware()
        if self.on_setpoint is not None:
            self.on_setpoint()

    def _param_value(self, mav: Any, index: int) -> Any:
        params = self.fw.params
        spec = params.spec_at(index)
        return mav.param_value_encode(
            spec.name.encode("ascii"), params.value_at(index), spec.mav_type, len(params), index
        )

    def _on_param_request_list(self, link: Link, msg: Any) -> None:
        if not self._for_us(msg):
            return
        for i in range(len(self.fw.params)):
            self._reply(link, self._param_value(link.mav, i))

    def _on_param_request_read(self, link: Link, msg: Any) -> None:
        if not self._for_us(msg):
            return
        params = self.fw.params
        index = msg.param_index
        if index < 0:
            name = _param_name(msg.param_id)
            if name not in params:
                return  # ArduPilot stays silent on unknown names
            index = params.index_of(name)
        if not 0 <= index < len(params):
            return
        self._reply(link, self._param_value(link.mav, index))

    def _on_param_set(self, link: Link, msg: Any) -> None:
        if not self._for_us(msg):
            return
        name = _param_name(msg.param_id)
        params = self.fw.params
        if name not in params:
            return
        ok, reason = params.set(name, float(msg.param_value))
        if not ok:
            self.fw.say(f"Param refused: {reason}", mavlink.MAV_SEVERITY_WARNING)
        self._broadcast_msg(lambda mav: self._param_value(mav, params.index_of(name)))

    def _on_request_data_stream(self, link: Link, msg: Any) -> None:
        if not self._for_us(msg):
            return
        groups = DATA_STREAM_GROUPS.get(msg.req_stream_id)
        if groups is None:
            return
        hz = float(msg.req_message_rate) if msg.start_stop else 0.0
        for group in groups:
            link.group_hz[group] = min(hz, 50.0)
        link.reschedule(self.now_s)

    def _on_timesync(self, link: Link, msg: Any) -> None:
        if msg.tc1 != 0:
            return  # a response to someone else's request
        self._reply(link, link.mav.timesync_encode(int(round(self.now_s * 1e9)), msg.ts1))

    def _on_setup_signing(self, link: Link, msg: Any) -> None:
        # As ArduPilot: only on a secure link (the TCP port) may a client install a key.
        if not link.secure or not self._for_us(msg):
            return
        key = bytes(msg.secret_key)
        self.signing_key = None if not any(key) else key
        for i, other in enumerate(self.links):
            other.setup_signing(self.signing_key, i)

    _handlers: dict[str, Callable[[MavlinkEndpoint, Link, Any], None]] = {
        "COMMAND_LONG": _on_command_long,
        "COMMAND_INT": _on_command_int,
        "SET_MODE": _on_set_mode,
        "SET_POSITION_TARGET_LOCAL_NED": _on_setpoint_local,
        "SET_POSITION_TARGET_GLOBAL_INT": _on_setpoint_global,
        "PARAM_REQUEST_LIST": _on_param_request_list,
        "PARAM_REQUEST_READ": _on_param_request_read,
        "PARAM_SET": _on_param_set,
        "REQUEST_DATA_STREAM": _on_request_data_stream,
        "TIMESYNC": _on_timesync,
        "SETUP_SIGNING": _on_setup_signing,
    }

    # ------------------------------------------------------------------ send
    def _reply(self, link: Link, msg: Any) -> None:
        link.mav.send(msg)
        self._log_msg(msg)

    def _broadcast_msg(self, build: Callable[[Any], Any]) -> None:
        for link in self.links:
            if not link.closed:
                link.mav.send(build(link.mav))
        self._log_msg(build(self._log_mav))

    def _drain_firmware(self) -> None:
        fw = self.fw
        if fw.outbox:
            texts, fw.outbox = fw.outbox, []
            for severity, text in texts:
                payload = text.encode("utf-8", "replace")[:50]
                self._broadcast_msg(lambda mav, s=severity, p=payload: mav.statustext_encode(s, p))
        if fw.events:
            events, fw.events = fw.events, []
            for event in events:
                if event == "home":
                    self._cache.clear()
                    msg = self._build("HOME_POSITION")
                    for link in self.links:
                        link.mav.send(msg)
                    self._log_msg(msg)

    def _send(self, link: Link, name: str) -> None:
        """Send stream ``name``, built once per tick for all links (and logged once)."""
        msg = self._cache.get(name)
        if msg is None:
            msg = self._build(name)
            self._cache[name] = msg
            self._log_msg(msg)
        link.mav.send(msg)

    def _send_fresh(self, link: Link, name: str) -> None:
        """Send ``name`` on one link, built from the state right now (a reply to a request)."""
        self._reply(link, self._build(name))

    def tick(self, now_s: float, *, skip: str | None = None) -> None:
        """Send every stream that has fallen due by sim time ``now_s`` on every link."""
        self.now_s = now_s
        self._cache.clear()
        self._drain_firmware()
        for link in self.links:
            if not link.closed:
                self._tick_link(link, now_s, skip)

    def _tick_link(self, link: Link, now_s: float, skip: str | None = None) -> None:
        eps = 1e-9
        for name, entry in link.schedule.items():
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

    # ------------------------------------------------------------------ tlog
    def _log_packet(self, buf: bytes) -> None:
        if self._log is not None:
            self._log.write(struct.pack(">Q", int(time.time() * 1e6)) + buf)

    def _log_msg(self, msg: Any) -> None:
        if self._log is not None:
            self._log_packet(bytes(msg.pack(self._log_mav)))
            self._log_mav.seq = (self._log_mav.seq + 1) % 256

    # ------------------------------------------------------------------ message builders
    def _build(self, name: str) -> Any:
        try:
            return getattr(self, f"_msg_{name.lower()}")(self._log_mav)
        except Exception as exc:  # noqa: BLE001 - a broken state must not stop the streams
            self.handler_errors += 1
            if self._errors_reported < 20:
                self._errors_reported += 1
                print(f"sitl: cannot build {name}: {exc!r}", file=sys.stderr)
            return self._log_mav.heartbeat_encode(
                self.fw.mav_type,
                mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                self.fw.base_mode(),
                self.fw.mode,
                mavlink.MAV_STATE_CRITICAL,
                3,
            )

    def _geo(self) -> tuple[float, float, float]:
        n = self.fw.nav
        if n is None:
            return self.fw.home.lat_deg, self.fw.home.lon_deg, self.fw.home.alt_m
        return ned_to_geodetic(self.fw.home, n.north_m, n.east_m, n.down_m)

    @property
    def _boot_ms(self) -> int:
        return int(round(self.now_s * 1000.0)) & 0xFFFFFFFF

    def _msg_heartbeat(self, mav: Any) -> Any:
        fw = self.fw
        return mav.heartbeat_encode(
            fw.mav_type, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, fw.base_mode(), fw.mode, fw.system_status(), 3
        )

    def _msg_sys_status(self, mav: Any) -> Any:
        present, enabled, health = self.fw.sensors()
        volt, amp, pct = self.fw.battery()
        return mav.sys_status_encode(
            present, enabled, health, 200, _u16(volt * 1000), _i16(amp * 100), pct, 0, 0, 0, 0, 0, 0
        )

    def _msg_gps_raw_int(self, mav: Any) -> Any:
        fw, n = self.fw, self.fw.nav
        lat, lon, alt = self._geo()
        ready = fw.ekf_ready
        vel = _u16(n.ground_speed_mps * 100) if n else 0
        cog = _cdeg(math.atan2(n.ve_mps, n.vn_mps)) if n and n.ground_speed_mps > 0.05 else 0
        return mav.gps_raw_int_encode(
            int(self.now_s * 1e6),
            3 if ready else 1,
            _deg7(lat),
            _deg7(lon),
            _i32(alt * 1000),
            80,
            120,
            vel,
            cog,
            12 if ready else 0,
            _i32(alt * 1000),
            300,
            500,
            100,
            0,
            0,
        )

    def _msg_global_position_int(self, mav: Any) -> Any:
        n = self.fw.nav
        lat, lon, alt = self._geo()
        if n is None:
            return mav.global_position_int_encode(
                self._boot_ms, _deg7(lat), _deg7(lon), _i32(alt * 1000), 0, 0, 0, 0, 0
            )
        return mav.global_position_int_encode(
            self._boot_ms,
            _deg7(lat),
            _deg7(lon),
            _i32(alt * 1000),
            _i32(-n.down_m * 1000),
            _i16(n.vn_mps * 100),
            _i16(n.ve_mps * 100),
            _i16(n.vd_mps * 100),
            _cdeg(n.yaw_rad),
        )

    def _msg_local_position_ned(self, mav: Any) -> Any:
        n = self.fw.nav
        if n is None:
            return mav.local_position_ned_encode(self._boot_ms, 0, 0, 0, 0, 0, 0)
        return mav.local_position_ned_encode(
            self._boot_ms, n.north_m, n.east_m, n.down_m, n.vn_mps, n.ve_mps, n.vd_mps
        )

    def _msg_attitude(self, mav: Any) -> Any:
        n = self.fw.nav
        if n is None:
            return mav.attitude_encode(self._boot_ms, 0, 0, 0, 0, 0, 0)
        return mav.attitude_encode(
            self._boot_ms, n.roll_rad, n.pitch_rad, n.yaw_rad, n.p_radps, n.q_radps, n.r_radps
        )

    def _msg_vfr_hud(self, mav: Any) -> Any:
        n = self.fw.nav
        _, _, alt = self._geo()
        if n is None:
            return mav.vfr_hud_encode(0, 0, 0, 0, alt, 0)
        heading = int(round(math.degrees(_finite_or(n.yaw_rad)))) % 360
        return mav.vfr_hud_encode(
            n.ground_speed_mps, n.ground_speed_mps, heading, self._throttle_pct(), alt, -n.vd_mps
        )

    def _outputs(self) -> list[float]:
        if self._actuator_outputs is not None:
            return [float(v) for v in self._actuator_outputs()]
        return list(self.fw.actuators)

    def _throttle_pct(self) -> int:
        out = self._outputs()
        if not out:
            return 0
        if self.fw.kind == "quad":
            w_max = getattr(self.fw, "max_rotor_radps", 925.0)
            return int(min(100, max(0, round(_finite_or(100 * sum(out) / (len(out) * w_max))))))
        return int(min(100, max(0, round(_finite_or(sum(abs(v) for v in out) / len(out))))))

    def _msg_extended_sys_state(self, mav: Any) -> Any:
        return mav.extended_sys_state_encode(self.fw.vtol_state(), self.fw.landed_state())

    def _msg_battery_status(self, mav: Any) -> Any:
        volt, amp, pct = self.fw.battery()
        cell = _u16(volt * 1000 / 4)
        cells = [cell] * 4 + [65535] * 6
        return mav.battery_status_encode(
            0,
            mavlink.MAV_BATTERY_FUNCTION_ALL,
            mavlink.MAV_BATTERY_TYPE_LIPO,
            32767,
            cells,
            _i16(amp * 100),
            _i32(self.fw.battery_consumed_mah),
            -1,
            pct,
        )

    def _msg_system_time(self, mav: Any) -> Any:
        return mav.system_time_encode(int((self.start_unix_s + self.now_s) * 1e6), self._boot_ms)

    def _msg_nav_controller_output(self, mav: Any) -> Any:
        o = self.fw.nav_output
        return mav.nav_controller_output_encode(
            0.0,
            0.0,
            _i16(math.degrees(o.nav_bearing_rad)),
            _i16(math.degrees(o.target_bearing_rad)),
            _u16(o.wp_dist_m),
            o.alt_error_m,
            o.speed_error_mps,
            0.0,
        )

    def _msg_position_target_local_ned(self, mav: Any) -> Any:
        t = self.fw.position_target()
        if t is None:
            return mav.position_target_local_ned_encode(
                self._boot_ms, mavlink.MAV_FRAME_LOCAL_NED, IGNORE_ALL, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0
            )
        return mav.position_target_local_ned_encode(
            self._boot_ms,
            mavlink.MAV_FRAME_LOCAL_NED,
            t.type_mask(),
            t.north_m or 0.0,
            t.east_m or 0.0,
            t.down_m or 0.0,
            t.vn_mps or 0.0,
            t.ve_mps or 0.0,
            t.vd_mps or 0.0,
            0,
            0,
            0,
            t.yaw_rad or 0.0,
            t.yaw_rate_radps or 0.0,
        )

    def _msg_servo_output_raw(self, mav: Any) -> Any:
        out = self._outputs()
        if self.fw.kind == "quad":
            w_max = getattr(self.fw, "max_rotor_radps", 925.0)
            pwm = [_pwm(1000 + 1000 * v / w_max) for v in out]
        else:
            pwm = [_pwm(1500 + 5 * v) for v in out]
        pwm = (pwm + [0] * 8)[:8]
        return mav.servo_output_raw_encode(int(self.now_s * 1e6) & 0xFFFFFFFF, 0, *pwm)

    def _msg_home_position(self, mav: Any) -> Any:
        h = self.fw.home
        return mav.home_position_encode(
            _deg7(h.lat_deg),
            _deg7(h.lon_deg),
            _i32(h.alt_m * 1000),
            0.0,
            0.0,
            0.0,
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            0.0,
            0.0,
            int(self.now_s * 1e6),
        )

    def _msg_autopilot_version(self, mav: Any) -> Any:
        return mav.autopilot_version_encode(
            CAPABILITIES,
            FLIGHT_SW_VERSION,
            0,
            0,
            0,
            [0] * 8,
            [0] * 8,
            [0] * 8,
            0,
            0,
            0xC0051A0000000000 | self.sysid,
        )


def _param_name(raw: Any) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return str(raw).split("\x00", 1)[0]


def _finite_or(v: float, default: float = 0.0) -> float:
    return v if math.isfinite(v) else default


def _i16(v: float) -> int:
    return int(max(-32768, min(32767, round(_finite_or(v)))))


def _u16(v: float) -> int:
    return int(max(0, min(65535, round(_finite_or(v)))))


def _i32(v: float) -> int:
    return int(max(-2147483648, min(2147483647, round(_finite_or(v)))))


def _deg7(deg: float) -> int:
    return _i32(deg * 1e7)


def _cdeg(rad: float) -> int:
    return int(round(math.degrees(_finite_or(rad)) * 100)) % 36000


def _pwm(v: float) -> int:
    return int(max(0, min(65535, round(_finite_or(v)))))
