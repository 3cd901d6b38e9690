"""Garbage in, vehicle still up: 100,000 seeded random and mutated MAVLink packets over UDP and TCP.

A running ASV (speed-up 5, GUIDED, disarmed) is fed every kind of bad input a radio link or a buggy
client produces: random bytes, valid frames with a bad CRC, truncated frames, frames whose length byte
lies, unknown message ids, MAVLink 1 frames, "signed" frames without a signature, and valid-CRC frames
of every message of the ardupilotmega dialect (which includes common.xml) with random payloads, built
with pymavlink's own encoder, plus well-formed commands, setpoints and PARAM_SETs carrying NaN, +-inf
and huge numbers. Random payloads that would be a *legitimate* order to move, arm or change mode (the
state this test asserts is unchanged) are re-aimed at another system id or another command number;
the vehicle must parse them and ignore them, and must refuse every non-finite or out-of-range value.

Afterwards the same process (same PID, still running) answers a fresh TCP client and the fuzzed UDP
link (HEARTBEAT, PARAM_REQUEST_READ, COMMAND_LONG), is still in GUIDED and disarmed, has not moved,
kept every parameter the fuzz tried to set to NaN/inf/huge, and has not had signing switched on.
Deterministic: the corpus is a pure function of SEED. Budget: < 60 s wall on 2 busy cores.
"""

from __future__ import annotations

import math
import random
import select
import socket
import struct
import time
from collections.abc import Iterator

from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

from tests.integration import sitl_helpers as h

SEED = 20261214
N_PACKETS = 100_000
SYSID = 1
OTHER_SYSID = 77  # a system that is not the vehicle: random "orders" are re-aimed here
CHUNK = 100  # packets between two flow-control pings (the vehicle's UDP receive buffer is small)
FUZZ_WALL_S = 60.0
# A run of zero bytes longer than two maximal frames (280 B) completes any frame a truncated or
# lying packet left open in the vehicle's parser, so the ping after it is parsed cleanly.
FLUSH = bytes(600)
PING_TS1_BASE = 0x5EED_0000_0000_0000

# Commands that, with the right parameters, arm, move or change the mode: random payloads never
# carry these ids (the NaN/inf/huge cases send them on purpose, with values that must be refused).
STATE_CHANGING_COMMANDS = frozenset({
    mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_CMD_NAV_TAKEOFF,
    mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, mavlink.MAV_CMD_DO_CHANGE_SPEED,
    mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, mavlink.MAV_CMD_DO_FLIGHTTERMINATION,
    mavlink.MAV_CMD_DO_REPOSITION, mavlink.MAV_CMD_MISSION_START, mavlink.MAV_CMD_DO_SET_HOME,
    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_CONDITION_YAW,
    mavlink.MAV_CMD_DO_PAUSE_CONTINUE, mavlink.MAV_CMD_NAV_LOITER_UNLIM, mavlink.MAV_CMD_DO_MOTOR_TEST,
})
# Parameters the fuzz tries to set to values that must be refused (names that exist on the ASV).
PARAMS_POKED = ("GUID_TIMEOUT", "WP_SPEED")
# Commands whose meaningful parameters (0-based indices) get NaN/inf/huge: each must be refused.
# (Commands without meaningful parameters, e.g. RTL, are legitimate whatever the padding holds.)
NON_FINITE_TARGETS = (
    (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0,)), (mavlink.MAV_CMD_DO_SET_MODE, (0, 1)),
    (mavlink.MAV_CMD_NAV_TAKEOFF, (6,)), (mavlink.MAV_CMD_DO_CHANGE_SPEED, (1,)),
    (mavlink.MAV_CMD_DO_SET_HOME, (4, 5, 6)), (mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (0, 1)),
    (mavlink.MAV_CMD_REQUEST_MESSAGE, (0,)), (mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, (0,)),
    (mavlink.MAV_CMD_CONDITION_YAW, (0, 1)), (mavlink.MAV_CMD_NAV_WAYPOINT, (4, 5, 6)),
)
NON_FINITE = (math.nan, math.inf, -math.inf, 3.0e38, -3.0e38, 1.0e30)

# type_mask bit of each SET_POSITION_TARGET_LOCAL_NED float (x..yaw_rate); 0 = accelerations, skipped.
_SETPOINT_BITS = (1, 2, 4, 8, 16, 32, 0, 0, 0, 1024, 2048)
_ORDERS = ("COMMAND_LONG", "COMMAND_INT", "SET_MODE", "SETUP_SIGNING", "SET_POSITION_TARGET_LOCAL_NED",
           "SET_POSITION_TARGET_GLOBAL_INT")
_MESSAGE_CLASSES = [mavlink.mavlink_map[k] for k in sorted(mavlink.mavlink_map)]
_KNOWN_IDS = frozenset(mavlink.mavlink_map)


def _frame_v2(msg_id: int, payload: bytes, crc_extra: int, seq: int, sysid: int = 255, compid: int = 190,
              incompat: int = 0) -> bytes:
    """A MAVLink 2 frame, checksum computed as pymavlink does (X.25 over header+payload+crc_extra)."""
    header = struct.pack("<BBBBBBBHB", 0xFD, len(payload), incompat, 0, seq & 0xFF, sysid, compid,
                         msg_id & 0xFFFF, msg_id >> 16)
    crc = mavlink.x25crc(header[1:] + payload)
    crc.accumulate(struct.pack("B", crc_extra))
    return header + payload + struct.pack("<H", crc.crc)


class Corpus:
    """The seeded stream of hostile packets; ``link`` is "udp" or "tcp" (SETUP_SIGNING is only
    re-aimed on TCP, the secure link where installing a key is legitimate)."""

    def __init__(self, seed: int) -> None:
        self.rng = random.Random(seed)
        self.mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.mav.robust_parsing = True
        self.seq = 0
        self.counts: dict[str, int] = {}
        self._kinds = [
            (self.random_bytes, 10), (self.random_payload, 40), (self.bad_crc, 8), (self.truncated, 8),
            (self.wrong_length, 8), (self.unknown_id, 6), (self.bit_flips, 6), (self.mavlink1, 4),
            (self.fake_signed, 3), (self.non_finite, 7),
        ]
        self._weights = [w for _, w in self._kinds]

    def packets(self, n: int, link: str) -> Iterator[bytes]:
        for _ in range(n):
            kind = self.rng.choices(self._kinds, self._weights)[0][0]
            self.counts[kind.__name__] = self.counts.get(kind.__name__, 0) + 1
            yield kind(link)

    # -- valid messages -------------------------------------------------------------------------
    def _valid(self, link: str) -> bytes:
        """A valid frame of a random dialect message with random field values (pymavlink encoder)."""
        cls = self.rng.choice(_MESSAGE_CLASSES)
        payload = self.rng.randbytes(cls.unpacker.size)
        frame = _frame_v2(cls.id, payload, cls.crc_extra, self.seq)
        self.seq += 1
        msg = self.mav.decode(bytearray(frame))
        self._disarm_orders(msg, link)
        return bytes(msg.pack(self.mav))

    def _disarm_orders(self, msg: mavlink.MAVLink_message, link: str) -> None:
        name = msg.get_type()
        if name in ("COMMAND_LONG", "COMMAND_INT") and msg.command in STATE_CHANGING_COMMANDS:
            msg.command = 31000 + msg.command % 1000  # MAV_CMD_USER range: unsupported here
        elif (name in ("SET_MODE", "SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT")
              or (name == "SETUP_SIGNING" and link == "tcp")):
            msg.target_system = OTHER_SYSID

    def random_payload(self, link: str) -> bytes:
        return self._valid(link)

    # -- mutations ------------------------------------------------------------------------------
    def random_bytes(self, link: str) -> bytes:
        data = bytearray(self.rng.randbytes(self.rng.randint(1, 300)))
        if self.rng.random() < 0.5:  # start like a frame so the parser commits to it
            data[0] = self.rng.choice((0xFD, 0xFE))
        return bytes(data)

    def bad_crc(self, link: str) -> bytes:
        frame = bytearray(self._valid(link))
        frame[-1 - self.rng.randint(0, 1)] ^= 1 << self.rng.randint(0, 7)
        return bytes(frame)

    def truncated(self, link: str) -> bytes:
        frame = self._valid(link)
        return frame[:self.rng.randint(1, len(frame) - 1)]

    def wrong_length(self, link: str) -> bytes:
        frame = bytearray(self._valid(link))
        true_len = frame[1]
        lie = self.rng.choice([n for n in (0, 1, true_len - 1, true_len + 1, 255, self.rng.randint(0, 255))
                               if 0 <= n <= 255 and n != true_len] or [255])
        if self.rng.random() < 0.5:  # the lie is self-consistent: checksum recomputed over it
            msg_id = frame[7] | frame[8] << 8 | frame[9] << 16
            payload = bytes(frame[10:10 + true_len]).ljust(lie, b"\0")[:lie]
            return _frame_v2(msg_id, payload, mavlink.mavlink_map[msg_id].crc_extra, frame[4])
        frame[1] = lie
        return bytes(frame)

    def unknown_id(self, link: str) -> bytes:
        msg_id = self.rng.randint(0, 0xFFFFFF)
        while msg_id in _KNOWN_IDS:
            msg_id = self.rng.randint(0, 0xFFFFFF)
        return _frame_v2(msg_id, self.rng.randbytes(self.rng.randint(0, 255)), self.rng.randint(0, 255),
                         self.seq)

    def bit_flips(self, link: str) -> bytes:
        frame = bytearray(self._valid(link))
        for _ in range(self.rng.randint(1, 4)):
            frame[self.rng.randrange(len(frame))] ^= 1 << self.rng.randint(0, 7)
        return bytes(frame)

    def mavlink1(self, link: str) -> bytes:
        cls = self.rng.choice([c for c in _MESSAGE_CLASSES if c.id < 256])
        payload = self.rng.randbytes(cls.unpacker.size)
        header = struct.pack("<BBBBBB", 0xFE, len(payload), self.seq & 0xFF, 255, 190, cls.id)
        crc = mavlink.x25crc(header[1:] + payload)
        crc.accumulate(struct.pack("B", cls.crc_extra))
        frame = bytearray(header + payload + struct.pack("<H", crc.crc))
        if cls.msgname in _ORDERS:
            frame[-1] ^= 0xFF  # never a valid order
        return bytes(frame)

    def fake_signed(self, link: str) -> bytes:
        """Signed-flag frames: with no signature, with a garbage one, or with a random key's."""
        frame = bytearray(self._valid(link))
        if frame[0] != 0xFD:
            return bytes(frame)
        msg_id = frame[7] | frame[8] << 8 | frame[9] << 16
        payload = bytes(frame[10:10 + frame[1]])
        signed = _frame_v2(msg_id, payload, mavlink.mavlink_map[msg_id].crc_extra, frame[4], incompat=1)
        return signed + self.rng.randbytes(self.rng.choice((0, 6, 13)))

    def non_finite(self, link: str) -> bytes:
        """Well-formed messages addressed to the vehicle with NaN, +-inf or huge numbers."""
        bad = self.rng.choice(NON_FINITE)
        m = self.mav
        choice = self.rng.randrange(9)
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
            extreme = (2**31 - 1, -2**31)
            msg = m.command_int_encode(SYSID, 1, self.rng.choice((0, 3, 6, 255)), cmd, 0, 0, bad, bad, bad,
                                       bad, self.rng.choice(extreme), self.rng.choice(extreme), bad)
        elif choice == 2:
            # The bad number sits in a field the mask says is used (accelerations aside: never used).
            mask = self.rng.choice((h.MASK_VELOCITY, h.MASK_VELOCITY_YAW, h.MASK_VELOCITY_YAW_RATE,
                                    h.MASK_POSITION, h.MASK_POSITION_YAW, 0x09C0))
            vals = [self.rng.choice(NON_FINITE) for _ in range(11)]
            used = [i for i, bit in enumerate(_SETPOINT_BITS) if bit and not mask & bit]
            vals[self.rng.choice(used)] = bad
            frame = self.rng.choice((1, 7, 8, 9))
            msg = m.set_position_target_local_ned_encode(0, SYSID, 1, frame, mask, *vals)
        elif choice == 3:
            vals = [0.0] * 9
            if self.rng.random() < 0.5:
                mask, lat, lon = h.MASK_VELOCITY, 0, 0
                vals[self.rng.randint(1, 3)] = bad
            else:
                mask = h.MASK_POSITION
                lat, lon = self.rng.choice(((2**31 - 1, 0), (-2**31, 2**31 - 1), (386936000, -92200000)))
                vals[0] = bad
            msg = m.set_position_target_global_int_encode(0, SYSID, 1, self.rng.choice((5, 6, 11)), mask, lat,
                                                          lon, *vals)
        elif choice == 4:
            name = self.rng.choice(PARAMS_POKED).encode()
            msg = m.param_set_encode(SYSID, 1, name, bad, self.rng.choice((9, 6, 0, 200)))
        elif choice == 5:
            msg = m.set_mode_encode(SYSID, self.rng.choice((0, 1, 129, 255)),
                                    self.rng.choice((0xFFFFFFFF, 0x7FFFFFFF, 1000, 2**31)))
        elif choice == 6:
            msg = m.request_data_stream_encode(SYSID, 1, self.rng.randint(0, 255), 0xFFFF, 1)
        elif choice == 7:
            msg = m.param_request_read_encode(SYSID, 1, self.rng.randbytes(16),
                                              self.rng.choice((-32768, 32767, -2)))
        else:
            msg = m.timesync_encode(self.rng.choice((0, -2**63, 2**63 - 1)),
                                    self.rng.choice((-2**63, 2**63 - 1)))
        return bytes(msg.pack(m))


def test_corpus_is_deterministic_and_mostly_valid_frames() -> None:
    """Same seed, same bytes; and pymavlink itself accepts the random-payload frames (valid CRC)."""
    a = list(Corpus(SEED).packets(2000, "udp"))
    b = list(Corpus(SEED).packets(2000, "udp"))
    assert a == b
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    ok = 0
    c = Corpus(SEED + 1)
    for _ in range(500):
        frame = c.random_payload("udp")
        msgs = parser.parse_buffer(bytes(FLUSH) + frame) or []
        ok += sum(1 for m in msgs if m.get_type() != "BAD_DATA")
    assert ok >= 495, ok


class _Peer:
    """Our end of one link to the vehicle: a pymavlink parser over raw socket bytes."""

    def __init__(self, name: str, sock: socket.socket, send) -> None:
        self.name = name
        self.sock = sock
        self.send = send
        self.parser = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.parser.robust_parsing = True
        self.pings_sent = 0
        self.pings_answered = 0
        self.rx_from_vehicle = 0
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
                    self.rx_from_vehicle += 1
                    out.append(m)
                    if m.get_type() == "STATUSTEXT":
                        self.texts.add(m.text)
            r, _, _ = select.select([self.sock], [], [], 0.0)
        return out

    def ping(self, timeout_s: float = 3.0) -> bool:
        """TIMESYNC request after a parser flush; True once the vehicle's answer is back."""
        ts1 = PING_TS1_BASE + self.pings_sent
        self.pings_sent += 1
        self.send(FLUSH + bytes(self.parser.timesync_encode(0, ts1).pack(self.parser)))
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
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


def _state(conn) -> tuple[object, object, dict[str, float]]:
    hb = h.wait_msg(conn, "HEARTBEAT", timeout_s=5.0)
    pos = h.wait_msg(conn, "LOCAL_POSITION_NED", timeout_s=5.0)
    params = {}
    for name in PARAMS_POKED:
        conn.mav.param_request_read_send(SYSID, 1, name.encode(), -1)
        pv = h.wait_msg(conn, "PARAM_VALUE", lambda m, n=name: m.param_id == n, timeout_s=5.0)
        params[name] = pv.param_value
    return hb, pos, params


def test_vehicle_survives_100k_hostile_packets_over_udp_and_tcp(processes):
    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listener.bind(("127.0.0.1", 0))
    listener.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
    sitl = h.start_sitl(processes, "asv", "--speedup", "5", sysid=SYSID, udp_out=[listener.getsockname()[1]],
                        ready_timeout_s=30.0)
    pid = sitl.proc.pid
    r, _, _ = select.select([listener], [], [], 10.0)
    assert r, "no UDP telemetry from the vehicle within 10 s"
    _, vehicle_udp = listener.recvfrom(65536)

    conn = h.connect(sitl.url)
    h.wait_ready_to_arm(conn)
    assert h.set_mode(conn, h.ROVER["GUIDED"]) == mavlink.MAV_RESULT_ACCEPTED
    h.wait_msg(conn, "HEARTBEAT", lambda m: m.custom_mode == h.ROVER["GUIDED"], what="in GUIDED")
    hb0, pos0, params0 = _state(conn)
    assert not hb0.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    conn.close()

    tcp = socket.create_connection(("127.0.0.1", sitl.tcp_port), timeout=5.0)
    tcp.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    udp = _Peer("udp", listener, lambda b: listener.sendto(b, vehicle_udp))
    tcp_peer = _Peer("tcp", tcp, tcp.sendall)
    corpus = Corpus(SEED)
    sent = {"udp": 0, "tcp": 0}
    deadline = time.monotonic() + FUZZ_WALL_S
    chunk = 0
    while sent["udp"] + sent["tcp"] < N_PACKETS:
        assert time.monotonic() < deadline, f"fuzz not done within {FUZZ_WALL_S} s: {sent}"
        assert sitl.proc.poll() is None, f"vehicle died after {sent} packets"
        peer = udp if chunk % 2 == 0 else tcp_peer
        n = min(CHUNK, N_PACKETS - sent["udp"] - sent["tcp"])
        packets = list(corpus.packets(n, peer.name))
        if peer is udp:
            for p in packets:
                listener.sendto(p, vehicle_udp)
        else:
            tcp.sendall(b"".join(packets))
        sent[peer.name] += n
        peer.ping()
        chunk += 1

    # Still the same, running process; it answered (almost) every ping while being fuzzed.
    assert sitl.proc.poll() is None and sitl.proc.pid == pid
    assert sent["udp"] + sent["tcp"] == N_PACKETS and min(sent.values()) >= 0.45 * N_PACKETS
    for peer in (udp, tcp_peer):
        assert peer.pings_answered == peer.pings_sent, (peer.name, peer.pings_answered, peer.pings_sent)
    # The hostile values reached the firmware and were refused there (its STATUSTEXTs say so).
    texts = udp.texts | tcp_peer.texts
    assert any("non-finite" in t for t in texts), sorted(texts)
    assert any(t.startswith("Param refused") for t in texts), sorted(texts)

    # It answers on the fuzzed UDP link: PARAM_REQUEST_READ by index, COMMAND_LONG with an ACK.
    pv = udp.request(lambda m: m.param_request_read_encode(SYSID, 1, b"", 0), "PARAM_VALUE",
                     lambda m: m.param_index == 0)
    assert pv.param_id == "GUID_TIMEOUT"
    version_id = mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION
    ack = udp.request(lambda m: m.command_long_encode(SYSID, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                                      version_id, 0, 0, 0, 0, 0, 0),
                      "COMMAND_ACK", lambda m: m.command == mavlink.MAV_CMD_REQUEST_MESSAGE)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    tcp.close()

    # And to a brand-new TCP client, in the same state: GUIDED, disarmed, not moved, params kept.
    conn = h.connect(sitl.url)
    hb1, pos1, params1 = _state(conn)
    assert (hb1.type, hb1.autopilot, hb1.get_srcSystem()) == (
        mavlink.MAV_TYPE_SURFACE_BOAT, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, SYSID)
    assert hb1.custom_mode == h.ROVER["GUIDED"]
    assert not hb1.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    moved_m = h.distance_m((pos0.x, pos0.y, pos0.z), (pos1.x, pos1.y, pos1.z))
    assert moved_m < 0.01, f"disarmed vehicle moved {moved_m:.3f} m during the fuzz"
    assert params1 == params0, "a NaN/inf/huge PARAM_SET was accepted"
    assert not hb1._signed, "fuzz switched MAVLink signing on"  # noqa: SLF001 - pymavlink's flag
    assert h.command(conn, mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HOME_POSITION) == 0
    home = h.wait_msg(conn, "HOME_POSITION")
    assert abs(home.latitude * 1e-7 - 38.6936) < 1e-6 and abs(home.longitude * 1e-7 + 9.22) < 1e-6
    conn.close()
    listener.close()

    # No handler raised (the endpoint catches and prints "sitl: error handling ..." if one does).
    assert processes.stop(sitl.proc) == 0
    log = sitl.proc.stdout.read().decode("utf-8", "replace")
    problems = [line for line in log.splitlines() if "error" in line.lower() or "Traceback" in line]
    assert not problems, "\n".join(problems[:20])
    print(f"fuzz: {sent} packets, kinds {corpus.counts}, refusals {sorted(texts)}, "
          f"pings udp {udp.pings_answered}/{udp.pings_sent} "
          f"tcp {tcp_peer.pings_answered}/{tcp_peer.pings_sent}")
