"""MAVLink FTP (FILE_TRANSFER_PROTOCOL) as ArduPilot's GCS_FTP.cpp serves it, for one file:
``@PARAM/param.pck``, the whole parameter table packed as AP_Filesystem_Param.cpp packs it, so that
MAVProxy and QGroundControl load every parameter in one transfer (docs/reference/ardupilot.md §13).
Everything else is answered at once with a NACK (no file system here): FileNotFound for a file or
directory, Fail for an operation this vehicle does not do.

The header is ArduPilot's: seq (uint16), session, opcode, size, req_opcode, burst_complete, a pad
byte and offset (uint32), then up to 239 bytes of data; a reply's seq is the request's plus one and
it is addressed to the requester. Sessions are per link, system, component and session number; a
repeated request (same seq) gets the last reply again. BurstReadFile sends the file from the
offset in packets of the request's size (239 if 0), ``burst_complete`` on the last, and NACKs
EndOfFile past the end; OpenFileRO's ACK carries a size estimate (12 bytes per parameter, as
ArduPilot's ``stat``). The pack is built when a session opens it, with the first read's size fixing
the padding that keeps any value from straddling two reads.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from enum import IntEnum
from typing import TYPE_CHECKING, Any

from autopilot.parameters import AP_PARAM_TYPE, INT8, INT16, INT32, REAL32, ParameterTable

if TYPE_CHECKING:
    from autopilot.mavlink.endpoint import MavlinkEndpoint
    from autopilot.mavlink.links import Link

HEADER = struct.Struct("<HBBBBBBI")
DATA_MAX = 239  # 251-byte payload minus the 12-byte header
MAX_SESSIONS = 3  # GCS_FTP's session table
SESSION_TIMEOUT_S = 3.0  # FTP_SESSION_TIMEOUT: an idle session may be taken over after this (wall)
PARAM_FILE = "@PARAM/param.pck"
MAGIC, MAGIC_DEFAULTS = 0x671B, 0x671C
_VALUE_FORMAT = {INT8: "<b", INT16: "<h", INT32: "<i"}


class Op(IntEnum):
    NONE = 0
    TERMINATE_SESSION = 1
    RESET_SESSIONS = 2
    LIST_DIRECTORY = 3
    OPEN_FILE_RO = 4
    READ_FILE = 5
    CREATE_FILE = 6
    WRITE_FILE = 7
    REMOVE_FILE = 8
    CREATE_DIRECTORY = 9
    REMOVE_DIRECTORY = 10
    OPEN_FILE_WO = 11
    TRUNCATE_FILE = 12
    RENAME = 13
    CALC_FILE_CRC32 = 14
    BURST_READ_FILE = 15
    ACK = 128
    NACK = 129


class Err(IntEnum):
    NONE = 0
    FAIL = 1
    FAIL_ERRNO = 2
    INVALID_DATA_SIZE = 3
    INVALID_SESSION = 4
    NO_SESSIONS_AVAILABLE = 5
    END_OF_FILE = 6
    UNKNOWN_COMMAND = 7
    FILE_EXISTS = 8
    FILE_PROTECTED = 9
    FILE_NOT_FOUND = 10


_NAMED_OPS = (Op.LIST_DIRECTORY, Op.OPEN_FILE_RO, Op.CALC_FILE_CRC32, Op.REMOVE_FILE, Op.REMOVE_DIRECTORY)


def pack_params(params: ParameterTable, read_size: int, with_defaults: bool) -> bytes:
    """param.pck: header (magic, count, total), then per parameter its type and flags, the name's
    length and what it shares with the previous name, the rest of the name and the value (and the
    default when it differs, with ``with_defaults``); zero bytes pad a value away from a read
    boundary (AP_Filesystem_Param::pack_param)."""
    count = len(params)
    out = bytearray(struct.pack("<HHH", MAGIC_DEFAULTS if with_defaults else MAGIC, count, count))
    last = b""
    for i in range(count):
        spec = params.spec_at(i)
        name = spec.name.encode("ascii")
        common = 0
        while common < min(len(name), len(last), 15) and name[common] == last[common]:
            common += 1
        if common == len(name):  # the name must keep at least one byte of its own
            common -= 1
        suffix = name[common:]
        fmt = _VALUE_FORMAT.get(spec.ptype, "<f")
        value = params.value_at(i)
        data = struct.pack(fmt, value if spec.ptype == REAL32 else int(value))
        default = float(spec.default)
        add_default = with_defaults and value != default
        if add_default:
            data += struct.pack(fmt, default if spec.ptype == REAL32 else int(default))
        entry_len = 2 + len(suffix) + len(data)
        type_len = struct.calcsize(fmt)
        if type_len > 1 and read_size > 0:
            mod = (len(out) + entry_len) % read_size
            if 0 < mod < type_len:
                out += bytes(type_len - mod)
        out.append(AP_PARAM_TYPE[spec.ptype] | (int(add_default) << 4))
        out.append(common | ((len(suffix) - 1) << 4))
        out += suffix + data
        last = name
    return bytes(out)


@dataclass
class _Session:
    key: tuple[int, int, int, int]  # link number, sysid, compid, session
    last_s: float = 0.0
    open: bool = False
    with_defaults: bool = False
    data: bytes | None = None
    last_reply: tuple[int, list[bytes]] | None = None  # (request seq, the replies sent)
    extra: dict[str, Any] = field(default_factory=dict)


class FtpServer:
    """The FTP side of one vehicle's endpoint."""

    def __init__(self) -> None:
        self.sessions: list[_Session] = []

    def handle(self, ep: MavlinkEndpoint, link: Link, msg: Any, now_wall_s: float) -> None:
        payload = bytes(msg.payload)
        if len(payload) < HEADER.size:
            return
        seq, session, opcode, size, _req, _burst, _pad, offset = HEADER.unpack_from(payload)
        data = payload[HEADER.size:HEADER.size + min(size, DATA_MAX)]
        key = (id(link), msg.get_srcSystem(), msg.get_srcComponent(), session)
        reply = Reply(ep, link, msg, seq, session, opcode)
        if opcode == Op.RESET_SESSIONS:
            self.sessions = [s for s in self.sessions if s.key[:3] != key[:3]]
            reply.send(Op.ACK)
            return
        if opcode in (Op.ACK, Op.NACK):
            return  # GCS_FTP eats these
        s = self._session(key, now_wall_s)
        if s is None:
            reply.nack(Err.NO_SESSIONS_AVAILABLE)
            return
        s.last_s = now_wall_s
        if s.last_reply is not None and s.last_reply[0] == seq:
            for buf in s.last_reply[1]:  # a repeated request: the same answer again
                reply.resend(buf)
            return
        reply.record = []
        op = Op(opcode) if opcode in Op._value2member_map_ else None
        self._dispatch(s, reply, op, data, size, offset, ep)
        s.last_reply = (seq, reply.record)

    def _session(self, key: tuple[int, int, int, int], now: float) -> _Session | None:
        for s in self.sessions:
            if s.key == key:
                return s
        if len(self.sessions) < MAX_SESSIONS:
            s = _Session(key, now)
            self.sessions.append(s)
            return s
        oldest = min(self.sessions, key=lambda s: s.last_s)
        if now - oldest.last_s < SESSION_TIMEOUT_S:
            return None
        self.sessions.remove(oldest)
        s = _Session(key, now)
        self.sessions.append(s)
        return s

    def _dispatch(self, s: _Session, reply: Reply, op: Op | None, data: bytes, size: int, offset: int,
                  ep: MavlinkEndpoint) -> None:
        if op is None or op == Op.TRUNCATE_FILE:
            reply.nack(Err.FAIL)  # "Unsupported FTP" in GCS_FTP
        elif op == Op.NONE:
            reply.send(Op.ACK)
        elif op == Op.TERMINATE_SESSION:
            s.open, s.data = False, None
            reply.send(Op.ACK)
        elif op in _NAMED_OPS or op in (Op.CREATE_FILE, Op.OPEN_FILE_WO):
            name = data.split(b"\x00", 1)[0].decode("ascii", "replace")
            if op == Op.OPEN_FILE_RO and _is_param_file(name):
                if s.open:
                    reply.nack(Err.FAIL)  # one file per session
                    return
                s.open, s.data = True, None
                s.with_defaults = "withdefaults=1" in name
                ep.send_banner(reply.link)  # ArduPilot sends its banner when param.pck opens
                reply.send(Op.ACK, struct.pack("<I", 12 * len(ep.fw.params)))
            elif op in (Op.CREATE_FILE, Op.OPEN_FILE_WO):
                reply.nack(Err.FAIL)  # nothing here can be written
            else:
                reply.nack(Err.FILE_NOT_FOUND)
        elif op in (Op.READ_FILE, Op.BURST_READ_FILE):
            if not s.open:
                reply.nack(Err.FILE_NOT_FOUND)
                return
            want = min(size or DATA_MAX, DATA_MAX)
            if s.data is None:
                s.data = pack_params(ep.fw.params, want, s.with_defaults)
            if op == Op.READ_FILE:
                chunk = s.data[offset:offset + want]
                if not chunk:
                    reply.nack(Err.END_OF_FILE, offset=offset)
                else:
                    reply.send(Op.ACK, chunk, offset=offset)
                return
            pos = offset
            while True:
                chunk = s.data[pos:pos + want]
                if not chunk:
                    reply.nack(Err.END_OF_FILE, offset=pos)
                    return
                reply.send(Op.ACK, chunk, offset=pos, burst_complete=len(chunk) < want)
                pos += len(chunk)
                if len(chunk) < want:
                    reply.nack(Err.END_OF_FILE, offset=pos)  # the next read finds nothing
                    return
        else:  # write, mkdir, rename ...: no file system here
            reply.nack(Err.FAIL)


def _is_param_file(name: str) -> bool:
    if not name.startswith(PARAM_FILE):
        return False
    rest = name[len(PARAM_FILE):]
    return rest == "" or rest.startswith("?")


class Reply:
    """Replies to one request: seq + 1, then + 1 per further packet (a burst)."""

    def __init__(
        self, ep: MavlinkEndpoint, link: Link, msg: Any, seq: int, session: int, opcode: int
    ) -> None:
        self.ep, self.link, self.session, self.opcode = ep, link, session, opcode
        self.target = (msg.get_srcSystem(), msg.get_srcComponent())
        self.seq = (seq + 1) & 0xFFFF
        self.record: list[bytes] = []

    def send(self, op: Op, data: bytes = b"", *, offset: int = 0, burst_complete: bool = False) -> None:
        payload = HEADER.pack(self.seq, self.session, op, len(data), self.opcode, int(burst_complete), 0,
                              offset) + data
        self.seq = (self.seq + 1) & 0xFFFF
        self.record.append(payload)
        self.resend(payload)

    def nack(self, err: Err, *, offset: int = 0) -> None:
        self.send(Op.NACK, bytes([err]), offset=offset)

    def resend(self, payload: bytes) -> None:
        body = payload + bytes(251 - len(payload))
        link = self.link
        self.ep.reply(link, link.mav.file_transfer_protocol_encode(0, self.target[0], self.target[1], body))
