"""A seeded stream of hostile MAVLink for a vehicle, and the driver that feeds it over UDP and TCP:
shared by tests/integration/test_fuzz.py (10^5 messages in `make test`) and bench/fuzz_mavlink.py
(10^6, messages per second).

Most packets are valid-CRC MAVLink 2 frames of EVERY message id of the ardupilotmega dialect (which
includes common.xml), cycled in a shuffled order so each id comes up as often as any other, their
fields drawn by type: float32/64 NaN, +-inf, +-max, the smallest normal and a denormal, -0.0, random
bit patterns; integers at their minimum, maximum, 0, +-1 and anywhere between; strings of random
length (none, some, all of their bytes; ASCII, UTF-8, invalid UTF-8, no terminating NUL) and arrays
of random values; payloads cut short at random (a receiver pads them with zeros). The rest is what a
radio link or a buggy client produces: random bytes, bad CRCs, truncated frames, length bytes that
lie, unknown ids, MAVLink 1 frames, "signed" frames with no or a garbage signature, and well-formed
orders aimed at the vehicle carrying NaN, inf and extreme numbers (which it must refuse).

Random payloads that would be a *legitimate* order to move, arm, change mode or install a signing
key (the state the test asserts is unchanged) are re-aimed at another system id or another command
number; the vehicle must parse them and ignore them. Deterministic: the corpus is a pure function of
the seed.
"""

from __future__ import annotations

import math
import random
import re
import select
import socket
import struct
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink

SYSID = 1
OTHER_SYSID = 77  # a system that is not the vehicle: random "orders" are re-aimed here
CHUNK = 100  # packets between two flow-control pings (the vehicle's UDP receive buffer is small)
# A run of zero bytes longer than two maximal frames (280 B) completes any frame a truncated or
# lying packet left open in the vehicle's parser, so the ping after it is parsed cleanly.
FLUSH = bytes(600)
PING_TS1_BASE = 0x5EED_0000_0000_0000

MASK_VELOCITY, MASK_VELOCITY_YAW, MASK_VELOCITY_YAW_RATE = 0x0DC7, 0x09C7, 0x05C7
MASK_POSITION, MASK_POSITION_YAW = 0x0DF8, 0x09F8

# Commands that, with the right parameters, arm, move, change the mode or the mission: random
# payloads never carry these ids (the non-finite cases send them on purpose, with values that must
# be refused).
STATE_CHANGING_COMMANDS = frozenset({
    mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_CMD_NAV_TAKEOFF,
    mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, mavlink.MAV_CMD_DO_CHANGE_SPEED,
    mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, mavlink.MAV_CMD_DO_FLIGHTTERMINATION,
    mavlink.MAV_CMD_DO_REPOSITION, mavlink.MAV_CMD_MISSION_START, mavlink.MAV_CMD_DO_SET_HOME,
    mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_CONDITION_YAW, mavlink.MAV_CMD_DO_PAUSE_CONTINUE,
    mavlink.MAV_CMD_NAV_LOITER_UNLIM, mavlink.MAV_CMD_DO_MOTOR_TEST, mavlink.MAV_CMD_DO_SET_MISSION_CURRENT,
    mavlink.MAV_CMD_DO_JUMP, mavlink.MAV_CMD_PREFLIGHT_STORAGE, mavlink.MAV_CMD_DO_SET_SERVO,
})
# Messages that order the vehicle about (or install a signing key on the secure TCP link): re-aimed.
ORDERS = frozenset({
    "SET_MODE", "SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT", "SET_ATTITUDE_TARGET",
    "MANUAL_CONTROL", "RC_CHANNELS_OVERRIDE", "SET_HOME_POSITION", "SET_GPS_GLOBAL_ORIGIN",
})
# Parameters the fuzz tries to set to NaN or infinities, which must be refused (names that exist on the
# ASV). A huge finite value is no longer refused: it is stored at the range's bound (docs/sitl.md).
PARAMS_POKED = ("GUID_TIMEOUT", "WP_SPEED")
# Commands whose meaningful parameters (0-based indices) get NaN/inf/huge: each must be refused.
NON_FINITE_TARGETS = (
    (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0,)), (mavlink.MAV_CMD_DO_SET_MODE, (0, 1)),
    (mavlink.MAV_CMD_NAV_TAKEOFF, (6,)), (mavlink.MAV_CMD_DO_CHANGE_SPEED, (1,)),
    (mavlink.MAV_CMD_DO_SET_HOME, (4, 5, 6)), (mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (0, 1)),
    (mavlink.MAV_CMD_REQUEST_MESSAGE, (0,)), (mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, (0,)),
    (mavlink.MAV_CMD_CONDITION_YAW, (0, 1)), (mavlink.MAV_CMD_NAV_WAYPOINT, (4, 5, 6)),
)
NON_FINITE = (math.nan, math.inf, -math.inf, 3.0e38, -3.0e38, 1.0e30)
# SET_MESSAGE_INTERVAL with real stream ids and intervals it must refuse (beyond int32, > 1 kHz, < -1).
BAD_INTERVALS_US = (1e30, 2.0**31, 2.0**40, 999.0, 1.0, -2.0, -1e9)
STREAM_IDS = (mavlink.MAVLINK_MSG_ID_ATTITUDE, mavlink.MAVLINK_MSG_ID_HEARTBEAT,
              mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, mavlink.MAVLINK_MSG_ID_SYS_STATUS)

# type_mask bit of each SET_POSITION_TARGET_LOCAL_NED float (x..yaw_rate); 0 = accelerations, skipped.
_SETPOINT_BITS = (1, 2, 4, 8, 16, 32, 0, 0, 0, 1024, 2048)
MESSAGE_CLASSES = [mavlink.mavlink_map[k] for k in sorted(mavlink.mavlink_map)]
DIALECT_IDS = frozenset(mavlink.mavlink_map)

F32_MAX, F32_MIN_NORMAL, F32_DENORMAL = 3.4028234663852886e38, 1.1754943508222875e-38, 1.401298464324817e-45
_F32_SPECIAL = (math.nan, math.inf, -math.inf, F32_MAX, -F32_MAX, F32_MIN_NORMAL, -F32_MIN_NORMAL,
                F32_DENORMAL, 0.0, -0.0, 1.0, -1.0)
_F64_SPECIAL = (math.nan, math.inf, -math.inf, 1.7976931348623157e308, -1.7976931348623157e308,
                2.2250738585072014e-308, 5e-324, 0.0, -0.0, 1.0, -1.0)
_INT_RANGE = {code: (-(2 ** (8 * size - 1)), 2 ** (8 * size - 1) - 1) for code, size in (("b", 1), ("h", 2),
                                                                                        ("i", 4), ("q", 8))}
_INT_RANGE.update({code: (0, 2 ** (8 * size) - 1) for code, size in (("B", 1), ("H", 2), ("I", 4), ("Q", 8))})
_TOKEN = re.compile(r"(\d*)([a-zA-Z])")


def frame_v2(msg_id: int, payload: bytes, crc_extra: int, seq: int, sysid: int = 255, compid: int = 190,
             incompat: int = 0) -> bytes:
    """A MAVLink 2 frame, checksum computed as pymavlink does (X.25 over header+payload+crc_extra)."""
    header = struct.pack("<BBBBBBBHB", 0xFD, len(payload), incompat, 0, seq & 0xFF, sysid, compid,
                         msg_id & 0xFFFF, msg_id >> 16)
    crc = mavlink.x25crc(header[1:] + payload)
    crc.accumulate(struct.pack("B", crc_extra))
    return header + payload + struct.pack("<H", crc.crc)


# Fields whose value decides whether a message is an order to this vehicle: a payload is never cut
# short before them (the receiver would read zeros there: target 0 = broadcast, or a command number
# with its high byte gone, which may be RTL or LAND).
_DECIDING = ("target_system", "target", "command")  # MANUAL_CONTROL names its target "target"


@dataclass(frozen=True)
class _Layout:
    """One message's wire layout: (field name, count, struct code) per field, in wire order, and the
    payload length below which a cut would change who it orders about."""

    cls: type
    fields: tuple[tuple[str, int, str], ...]
    keep: int

    @classmethod
    def of(cls, msg_cls: type) -> _Layout:
        tokens = _TOKEN.findall(msg_cls.unpacker.format.lstrip("<"))
        names = msg_cls.ordered_fieldnames
        assert len(tokens) == len(names), msg_cls.msgname
        keep, fmt = 0, "<"
        for name, (count, code) in zip(names, tokens, strict=True):
            fmt += count + code
            if name in _DECIDING:
                keep = struct.calcsize(fmt)
        fields = tuple((n, int(c or 1), code) for n, (c, code) in zip(names, tokens, strict=True))
        return cls(msg_cls, fields, keep)


LAYOUTS = [_Layout.of(c) for c in MESSAGE_CLASSES]
KEEP = {layout.cls.id: layout.keep for layout in LAYOUTS}


class TypedValues:
    """Field values drawn by wire type, extremes and nonsense included."""

    def __init__(self, rng: random.Random) -> None:
        self.rng = rng

    def scalar(self, code: str) -> float | int:
        rng = self.rng
        if code == "f":
            r = rng.random()
            if r < 0.45:
                return rng.choice(_F32_SPECIAL)
            if r < 0.75:
                return struct.unpack("<f", rng.randbytes(4))[0]  # any bit pattern, NaN payloads too
            return rng.uniform(-1e6, 1e6)
        if code == "d":
            r = rng.random()
            if r < 0.5:
                return rng.choice(_F64_SPECIAL)
            return struct.unpack("<d", rng.randbytes(8))[0]
        lo, hi = _INT_RANGE[code]
        r = rng.random()
        if r < 0.5:
            return rng.choice((lo, hi, 0, 1, hi - 1, -1 if lo < 0 else 2))
        return rng.randint(lo, hi)

    def text(self, n: int) -> bytes:
        rng = self.rng
        length = rng.choice((0, n, rng.randint(0, n)))
        kind = rng.randrange(4)
        if kind == 0:
            raw = bytes(rng.randrange(32, 127) for _ in range(length))
        elif kind == 1:
            raw = "é€✓"[rng.randrange(3)].encode() * (length // 3 + 1)
        elif kind == 2:
            raw = bytes(rng.randrange(128, 256) for _ in range(length))  # invalid UTF-8
        else:
            raw = rng.randbytes(length)
        return raw[:length]

    def payload(self, layout: _Layout, fix: Callable[[dict], None]) -> bytes:
        values: dict[str, object] = {}
        for name, count, code in layout.fields:
            if code == "s":
                values[name] = self.text(count)
            elif count > 1:
                values[name] = [self.scalar(code) for _ in range(count)]
            else:
                values[name] = self.scalar(code)
        fix(values)
        flat: list[object] = []
        for name, count, code in layout.fields:
            v = values[name]
            if count > 1 and code != "s":
                flat.extend(v)  # type: ignore[arg-type]
            else:
                flat.append(v)
        return layout.cls.unpacker.pack(*flat)


class Corpus:
    """The seeded stream of hostile packets; ``link`` is "udp" or "tcp" (SETUP_SIGNING is re-aimed on
    TCP only, the secure link where installing a key is legitimate)."""

    def __init__(self, seed: int) -> None:
        self.rng = random.Random(seed)
        self.values = TypedValues(self.rng)
        self.mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.mav.robust_parsing = True
        self.seq = 0
        self.counts: dict[str, int] = {}
        self.ids_sent: dict[int, int] = {}  # valid typed frames per message id
        self._cycle: list[_Layout] = []
        self._kinds = [
            (self.typed, 50), (self.random_bytes, 8), (self.bad_crc, 6), (self.truncated, 6),
            (self.wrong_length, 6), (self.unknown_id, 5), (self.bit_flips, 5), (self.mavlink1, 4),
            (self.fake_signed, 3), (self.non_finite, 7),
        ]
        self._weights = [w for _, w in self._kinds]

    def packets(self, n: int, link: str) -> Iterator[bytes]:
        for _ in range(n):
            kind = self.rng.choices(self._kinds, self._weights)[0][0]
            self.counts[kind.__name__] = self.counts.get(kind.__name__, 0) + 1
            yield kind(link)

    # -- valid messages -------------------------------------------------------------------------
    def _next_layout(self) -> _Layout:
        if not self._cycle:
            self._cycle = list(LAYOUTS)
            self.rng.shuffle(self._cycle)
        return self._cycle.pop()

    def _valid(self, link: str, count: bool = False) -> tuple[int, bytes]:
        """A valid frame of the next dialect message with typed random fields: (id, frame)."""
        layout = self._next_layout()
        name = layout.cls.msgname
        payload = self.values.payload(layout, lambda v: self._disarm_orders(name, v, link))
        # MAVLink 2 drops trailing zeros; some senders cut more (older versions without extensions):
        # the receiver pads with zeros either way.
        end = len(payload.rstrip(b"\0")) or 1
        if self.rng.random() < 0.2:
            end = self.rng.randint(1, end)
        end = max(end, layout.keep)
        frame = frame_v2(layout.cls.id, payload[:end], layout.cls.crc_extra, self.seq)
        self.seq += 1
        if count:
            self.ids_sent[layout.cls.id] = self.ids_sent.get(layout.cls.id, 0) + 1
        return layout.cls.id, frame

    def _disarm_orders(self, name: str, values: dict, link: str) -> None:
        if name in ("COMMAND_LONG", "COMMAND_INT") and values["command"] in STATE_CHANGING_COMMANDS:
            values["command"] = 31000 + values["command"] % 1000  # MAV_CMD_USER range: unsupported here
        elif name in ORDERS or (name == "SETUP_SIGNING" and link == "tcp"):
            values["target" if name == "MANUAL_CONTROL" else "target_system"] = OTHER_SYSID

    def typed(self, link: str) -> bytes:
        return self._valid(link, count=True)[1]

    # -- mutations ------------------------------------------------------------------------------
    def random_bytes(self, link: str) -> bytes:
        data = bytearray(self.rng.randbytes(self.rng.randint(1, 300)))
        if self.rng.random() < 0.5:  # start like a frame so the parser commits to it
            data[0] = self.rng.choice((0xFD, 0xFE))
        return bytes(data)

    def bad_crc(self, link: str) -> bytes:
        frame = bytearray(self._valid(link)[1])
        frame[-1 - self.rng.randint(0, 1)] ^= 1 << self.rng.randint(0, 7)
        return bytes(frame)

    def truncated(self, link: str) -> bytes:
        frame = self._valid(link)[1]
        return frame[: self.rng.randint(1, len(frame) - 1)]

    def wrong_length(self, link: str) -> bytes:
        msg_id, frame = self._valid(link)
        frame = bytearray(frame)
        true_len = frame[1]
        lie = self.rng.choice([n for n in (0, 1, true_len - 1, true_len + 1, 255, self.rng.randint(0, 255))
                               if 0 <= n <= 255 and n != true_len] or [255])
        if self.rng.random() < 0.5:  # the lie is self-consistent: checksum recomputed over it
            lie = max(lie, KEEP[msg_id])
            payload = bytes(frame[10 : 10 + true_len]).ljust(lie, b"\0")[:lie]
            return frame_v2(msg_id, payload, mavlink.mavlink_map[msg_id].crc_extra, frame[4])
        frame[1] = lie
        return bytes(frame)

    def unknown_id(self, link: str) -> bytes:
        msg_id = self.rng.randint(0, 0xFFFFFF)
        while msg_id in DIALECT_IDS:
            msg_id = self.rng.randint(0, 0xFFFFFF)
        return frame_v2(msg_id, self.rng.randbytes(self.rng.randint(0, 255)), self.rng.randint(0, 255),
                        self.seq)

    def bit_flips(self, link: str) -> bytes:
        frame = bytearray(self._valid(link)[1])
        for _ in range(self.rng.randint(1, 4)):
            frame[self.rng.randrange(len(frame))] ^= 1 << self.rng.randint(0, 7)
        return bytes(frame)

    def mavlink1(self, link: str) -> bytes:
        cls = self.rng.choice([c for c in MESSAGE_CLASSES if c.id < 256])
        payload = self.rng.randbytes(cls.unpacker.size)
        header = struct.pack("<BBBBBB", 0xFE, len(payload), self.seq & 0xFF, 255, 190, cls.id)
        crc = mavlink.x25crc(header[1:] + payload)
        crc.accumulate(struct.pack("B", cls.crc_extra))
        frame = bytearray(header + payload + struct.pack("<H", crc.crc))
        if cls.msgname in ORDERS or cls.msgname in ("COMMAND_LONG", "COMMAND_INT", "SETUP_SIGNING"):
            frame[-1] ^= 0xFF  # never a valid order
        return bytes(frame)

    def fake_signed(self, link: str) -> bytes:
        """Signed-flag frames: with no signature, a garbage one, or a random key's."""
        msg_id, frame = self._valid(link)
        payload = frame[10 : 10 + frame[1]]
        signed = frame_v2(msg_id, payload, mavlink.mavlink_map[msg_id].crc_extra, frame[4], incompat=1)
        return signed + self.rng.randbytes(self.rng.choice((0, 6, 13)))

    def non_finite(self, link: str) -> bytes:
        """Well-formed messages addressed to the vehicle with NaN, +-inf or extreme numbers."""
        bad = self.rng.choice(NON_FINITE)
        m = self.mav
        choice = self.rng.randrange(10)
        if choice == 0:
            cmd, meaningful = self.rng.choice(NON_FINITE_TARGETS)
            params = [0.0] * 7
            for i in meaningful:
                params[i] = self.rng.choice(NON_FINITE)
            params[self.rng.choice(meaningful)] = bad
            msg = m.command_long_encode(SYSID, 1, cmd, 0, *params)
        elif choice == 1:
            cmd = self.rng.choice((mavlink.MAV_CMD_DO_REPOSITION, mavlink.MAV_CMD_NAV_TAKEOFF,
                                   mavlink.MAV_CMD_DO_SET_HOME, mavlink.MAV_CMD_DO_CHANGE_SPEED))
            extreme = (2**31 - 1, -(2**31))
            msg = m.command_int_encode(SYSID, 1, self.rng.choice((0, 3, 6, 255)), cmd, 0, 0, bad, bad, bad,
                                       bad, self.rng.choice(extreme), self.rng.choice(extreme), bad)
        elif choice == 2:
            # The bad number sits in a field the mask says is used (accelerations aside: never used).
            mask = self.rng.choice((MASK_VELOCITY, MASK_VELOCITY_YAW, MASK_VELOCITY_YAW_RATE, MASK_POSITION,
                                    MASK_POSITION_YAW, 0x09C0))
            vals = [self.rng.choice(NON_FINITE) for _ in range(11)]
            used = [i for i, bit in enumerate(_SETPOINT_BITS) if bit and not mask & bit]
            vals[self.rng.choice(used)] = bad
            frame = self.rng.choice((1, 7, 8, 9))
            msg = m.set_position_target_local_ned_encode(0, SYSID, 1, frame, mask, *vals)
        elif choice == 3:
            vals = [0.0] * 9
            if self.rng.random() < 0.5:
                mask, lat, lon = MASK_VELOCITY, 0, 0
                vals[self.rng.randint(1, 3)] = bad
            else:
                mask = MASK_POSITION
                lat, lon = self.rng.choice(((2**31 - 1, 0), (-(2**31), 2**31 - 1), (386936000, -92200000)))
                vals[0] = bad
            msg = m.set_position_target_global_int_encode(0, SYSID, 1, self.rng.choice((5, 6, 11)), mask, lat,
                                                          lon, *vals)
        elif choice == 4:
            name = self.rng.choice(PARAMS_POKED).encode()
            value = self.rng.choice(NON_FINITE[:3])  # NaN, +-inf
            msg = m.param_set_encode(SYSID, 1, name, value, self.rng.choice((9, 6, 0, 200)))
        elif choice == 5:
            msg = m.set_mode_encode(SYSID, self.rng.choice((0, 1, 129, 255)),
                                    self.rng.choice((0xFFFFFFFF, 0x7FFFFFFF, 1000, 2**31)))
        elif choice == 6:
            msg = m.request_data_stream_encode(SYSID, 1, self.rng.randint(0, 255), 0xFFFF, 1)
        elif choice == 7:
            msg = m.param_request_read_encode(SYSID, 1, self.rng.randbytes(16),
                                              self.rng.choice((-32768, 32767, -2)))
        elif choice == 8:
            # A refused interval, or a GET of a real stream (what overflowed once a huge one was taken).
            stream = self.rng.choice(STREAM_IDS)
            if self.rng.random() < 0.5:
                msg = m.command_long_encode(SYSID, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, stream,
                                            self.rng.choice(BAD_INTERVALS_US), 0, 0, 0, 0, 0)
            else:
                msg = m.command_long_encode(SYSID, 1, mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, 0, stream,
                                            0, 0, 0, 0, 0, 0)
        else:
            msg = m.timesync_encode(self.rng.choice((0, -(2**63), 2**63 - 1)),
                                    self.rng.choice((-(2**63), 2**63 - 1)))
        return bytes(msg.pack(m))


class Peer:
    """Our end of one link to the vehicle: a pymavlink parser over raw socket bytes."""

    def __init__(self, name: str, sock: socket.socket, send: Callable[[bytes], object]) -> None:
        self.name = name
        self.sock = sock
        self.send = send
        self.parser = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.parser.robust_parsing = True
        self.pings_sent = 0
        self.pings_answered = 0
        self.texts: set[str] = set()

    def drain(self, timeout_s: float = 0.0) -> list[mavlink.MAVLink_message]:
        out: list[mavlink.MAVLink_message] = []
        r, _, _ = select.select([self.sock], [], [], timeout_s)
        while r:
            try:
                data = self.sock.recv(65536)
            except (BlockingIOError, InterruptedError):
                break
            if not data:
                raise AssertionError(f"{self.name}: the vehicle closed the link")
            for m in self.parser.parse_buffer(data) or []:
                if m.get_type() != "BAD_DATA" and m.get_srcSystem() == SYSID:
                    out.append(m)
                    if m.get_type() == "STATUSTEXT":
                        self.texts.add(m.text)
            r, _, _ = select.select([self.sock], [], [], 0.0)
        return out

    def ping(self, timeout_s: float = 3.0, resend_s: float = 0.5) -> bool:
        """TIMESYNC request after a parser flush, repeated every ``resend_s`` (a datagram may be lost:
        under the fuzz's stream requests the vehicle sends thousands of messages a second, more than
        this Python parser drains, and the kernel drops what overflows our receive buffer); True
        once the vehicle's answer is back."""
        ts1 = PING_TS1_BASE + self.pings_sent
        self.pings_sent += 1
        request = FLUSH + bytes(self.parser.timesync_encode(0, ts1).pack(self.parser))
        end = time.monotonic() + timeout_s
        next_send = time.monotonic()
        while time.monotonic() < end:
            if time.monotonic() >= next_send:
                self.send(request)
                next_send = time.monotonic() + resend_s
            for m in self.drain(0.05):
                if m.get_type() == "TIMESYNC" and m.ts1 == ts1 and m.tc1 != 0:
                    self.pings_answered += 1
                    return True
        return False

    def request(self, build, want: str, cond, timeout_s: float = 3.0) -> mavlink.MAVLink_message:
        self.send(FLUSH + bytes(build(self.parser).pack(self.parser)))
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            for m in self.drain(0.05):
                if m.get_type() == want and cond(m):
                    return m
        raise AssertionError(f"{self.name}: no {want} answer within {timeout_s} s")


@dataclass
class FuzzRun:
    """What one fuzz run sent and saw."""

    sent: dict[str, int] = field(default_factory=lambda: {"udp": 0, "tcp": 0})
    wall_s: float = 0.0
    corpus: Corpus | None = None
    peers: tuple[Peer, ...] = ()

    @property
    def total(self) -> int:
        return sum(self.sent.values())


def fuzz(proc, listener: socket.socket, vehicle_udp: tuple[str, int], tcp_port: int, n: int, seed: int,
         wall_limit_s: float, progress: Callable[[FuzzRun], None] | None = None) -> FuzzRun:
    """Send ``n`` packets, alternating chunks over the UDP link (``listener`` is our end) and a fresh
    TCP connection, pinging after every chunk (flow control, and proof the vehicle still answers).
    Fails if ``proc`` dies or the run passes ``wall_limit_s``."""
    tcp = socket.create_connection(("127.0.0.1", tcp_port), timeout=5.0)
    tcp.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    udp = Peer("udp", listener, lambda b: listener.sendto(b, vehicle_udp))
    tcp_peer = Peer("tcp", tcp, tcp.sendall)
    run = FuzzRun(corpus=Corpus(seed), peers=(udp, tcp_peer))
    start = time.monotonic()
    deadline = start + wall_limit_s
    chunk = 0
    while run.total < n:
        assert time.monotonic() < deadline, f"fuzz not done within {wall_limit_s} s: {run.sent}"
        assert proc.poll() is None, f"vehicle died after {run.sent} packets"
        peer = udp if chunk % 2 == 0 else tcp_peer
        k = min(CHUNK, n - run.total)
        packets = list(run.corpus.packets(k, peer.name))
        if peer is udp:
            for p in packets:
                listener.sendto(p, vehicle_udp)
        else:
            tcp.sendall(b"".join(packets))
        run.sent[peer.name] += k
        assert peer.ping(), f"{peer.name}: the vehicle stopped answering after {run.sent} packets"
        chunk += 1
        if progress is not None and chunk % 1000 == 0:
            run.wall_s = time.monotonic() - start
            progress(run)
    run.wall_s = time.monotonic() - start
    return run
