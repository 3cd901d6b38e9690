"""The coordination state one agent broadcasts to its neighbours each control period, and its wire format.

Wire format (little-endian, schema 1): 37 bytes + vehicle id (+ 8 per optional field):

    magic  "CS"          2 s
    schema u8            1
    flags  u8            bit 0: north/east present, bit 1: speed present
    seq    u32           sender's message counter, one per control period from 0
    segment u32          path segment index the vehicle is on (gamma is per segment, eq. 71-72)
    gamma, gamma_rate, sim_time_s   3 x f64
    [north_m, east_m]    2 x f64 (flag bit 0)
    [speed_mps]          f64     (flag bit 1)
    id_len u8, vehicle_id utf-8

Floats travel as f64 so a state decodes to exactly the numbers that were sent (lockstep runs in one process
and across processes then agree bit for bit). A reader rejects any other magic or schema with
``CoordStateError``.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

SCHEMA = 1
_MAGIC = b"CS"
_HEAD = struct.Struct("<2sBBIIddd")
_F64 = struct.Struct("<d")
_NE = struct.Struct("<dd")
_FLAG_NE = 0x01
_FLAG_SPEED = 0x02
_U32_MAX = 2**32 - 1
_ID_FORBIDDEN = set("/*$?#@ ")


class CoordStateError(ValueError):
    """A coordination-state payload or field is invalid: the message names the field and what is accepted."""


def check_key_chunk(name: str, value: object) -> str:
    """A mission or vehicle id must be one non-empty Zenoh key chunk: no '/', wildcards or spaces."""
    if not isinstance(value, str) or not value or _ID_FORBIDDEN & set(value) or len(value.encode()) > 255:
        raise CoordStateError(
            f"{name} must be a non-empty string of at most 255 bytes without '/', '*', '$', '?', '#', '@' "
            f"or spaces (it is a Zenoh key chunk), got {value!r}"
        )
    return value


def _finite(name: str, value: object, optional: bool = False) -> None:
    if optional and value is None:
        return
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise CoordStateError(f"CoordState.{name} must be a finite number, got {value!r}")


def _count(name: str, value: object) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= _U32_MAX:
        raise CoordStateError(f"CoordState.{name} must be an int in [0, 2**32 - 1], got {value!r}")


@dataclass(frozen=True)
class CoordState:
    """Coordination state of one vehicle at one control period.

    gamma: path parameter on the current segment (eq. 71-72), gamma_rate: its time derivative (1/s),
    sim_time_s: the sender's simulation time when the state was taken, seq: per-sender message counter.
    Optional: north_m/east_m (NED position, both or neither) and speed_mps.
    """

    vehicle_id: str
    segment: int
    gamma: float
    gamma_rate: float
    sim_time_s: float
    seq: int
    schema: int = SCHEMA
    north_m: float | None = None
    east_m: float | None = None
    speed_mps: float | None = None

    def __post_init__(self) -> None:
        check_key_chunk("CoordState.vehicle_id", self.vehicle_id)
        _count("segment", self.segment)
        _count("seq", self.seq)
        _finite("gamma", self.gamma)
        _finite("gamma_rate", self.gamma_rate)
        _finite("sim_time_s", self.sim_time_s)
        _finite("north_m", self.north_m, optional=True)
        _finite("east_m", self.east_m, optional=True)
        _finite("speed_mps", self.speed_mps, optional=True)
        if (self.north_m is None) != (self.east_m is None):
            raise CoordStateError("CoordState.north_m and east_m go together: give both or neither")
        if self.schema != SCHEMA:
            raise CoordStateError(
                f"CoordState.schema {self.schema!r} is not supported; this build writes {SCHEMA}"
            )


def encode(state: CoordState) -> bytes:
    flags = 0
    tail = b""
    if state.north_m is not None:
        flags |= _FLAG_NE
        tail += _NE.pack(state.north_m, state.east_m)
    if state.speed_mps is not None:
        flags |= _FLAG_SPEED
        tail += _F64.pack(state.speed_mps)
    vid = state.vehicle_id.encode()
    head = _HEAD.pack(
        _MAGIC, SCHEMA, flags, state.seq, state.segment, state.gamma, state.gamma_rate, state.sim_time_s
    )
    return head + tail + bytes((len(vid),)) + vid


def decode(payload: bytes) -> CoordState:
    """Parse one payload; raises ``CoordStateError`` (never anything else) on garbage or a foreign schema."""
    if not isinstance(payload, bytes | bytearray | memoryview):
        raise CoordStateError(f"payload must be bytes, got {type(payload).__name__}")
    data = bytes(payload)
    if len(data) < _HEAD.size + 1:
        raise CoordStateError(f"payload of {len(data)} bytes is too short for a coordination state")
    magic, schema, flags, seq, segment, gamma, gamma_rate, sim_time_s = _HEAD.unpack_from(data, 0)
    if magic != _MAGIC:
        raise CoordStateError(
            f"payload does not start with {_MAGIC!r} (got {magic!r}): not a coordination state"
        )
    if schema != SCHEMA:
        raise CoordStateError(
            f"coordination-state schema {schema} is not supported; this build reads {SCHEMA}"
        )
    if flags & ~(_FLAG_NE | _FLAG_SPEED):
        raise CoordStateError(f"unknown flag bits 0x{flags:02x} in a schema-{SCHEMA} coordination state")
    pos = _HEAD.size
    north = east = speed = None
    try:
        if flags & _FLAG_NE:
            north, east = _NE.unpack_from(data, pos)
            pos += _NE.size
        if flags & _FLAG_SPEED:
            (speed,) = _F64.unpack_from(data, pos)
            pos += _F64.size
        id_len = data[pos]
    except (struct.error, IndexError):
        raise CoordStateError("coordination-state payload is truncated in its optional fields") from None
    pos += 1
    if len(data) != pos + id_len:
        raise CoordStateError(
            f"coordination-state payload is {len(data)} bytes, its header says {pos + id_len}: "
            "truncated or padded"
        )
    try:
        vehicle_id = data[pos:].decode()
    except UnicodeDecodeError:
        raise CoordStateError("coordination-state vehicle_id is not valid UTF-8") from None
    return CoordState(
        vehicle_id=vehicle_id,
        segment=segment,
        gamma=gamma,
        gamma_rate=gamma_rate,
        sim_time_s=sim_time_s,
        seq=seq,
        north_m=north,
        east_m=east,
        speed_mps=speed,
    )
